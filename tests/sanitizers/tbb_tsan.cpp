// ThreadSanitizer does not see oneTBB's synchronisation: Debian's libtbb is not instrumented,
// so every hand-off through its scheduler would be reported as a race. Built with
// TBB_USE_PROFILING_TOOLS=2, oneTBB's headers announce their hand-offs through exported
// libtbb functions meant for Intel's threading tools; these definitions, linked into the TSan
// executables, take precedence over libtbb's and turn them into TSan's release and acquire:
//  - call_itt_notify: a task spawned, a wait_context released when a task ends and acquired
//    by its waiter, the aggregators' and queues' operations (on their own addresses);
//  - itt_task_begin, called as a flow-graph node's body starts: the body sees everything
//    released before it by any spawn. The scheduler hands the task over without telling the
//    headers which one, so this is coarser than the real hand-off: races between bodies
//    that run at the same time are still reported, races ordered only by it are not.
#include <oneapi/tbb/profiling.h>
#include <sanitizer/tsan_interface.h>

namespace tbb::detail::r1 {
namespace {
char spawned;  // the one address every spawn releases and every body start acquires
}  // namespace

void __TBB_EXPORTED_FUNC call_itt_notify(int t, void* ptr) {
  if (t == d1::acquired) {
    __tsan_acquire(ptr);
  } else if (t == d1::releasing) {
    __tsan_release(ptr);
    __tsan_release(&spawned);
  }
}

void __TBB_EXPORTED_FUNC itt_task_begin(d1::itt_domain_enum, void*, unsigned long long, void*,
                                        unsigned long long, string_resource_index) {
  __tsan_acquire(&spawned);
}

}  // namespace tbb::detail::r1

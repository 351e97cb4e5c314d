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
// And at exit, oneTBB's workers are joined before the process ends (see the end of the file).
#include <oneapi/tbb/global_control.h>
#include <oneapi/tbb/profiling.h>
#include <sanitizer/tsan_interface.h>

#include <cstdio>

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

// Without it the workers end after the main thread has left main(), and the last one frees
// libtbb's own tables (its copy of the process's CPU mask) on its way out, ordered after the
// main thread's reads of them only inside libtbb: TSan reported that as a race on 2 % of the
// flow graph tests' runs. Joining them here, after main() and before libtbb's own static
// destructors, puts that teardown on the main thread, after a pthread_join TSan sees.
namespace {
struct JoinWorkersAtExit {
  oneapi::tbb::task_scheduler_handle handle{oneapi::tbb::attach{}};
  ~JoinWorkersAtExit() {
    if (!oneapi::tbb::finalize(handle, std::nothrow))
      std::fputs("tbb_tsan: oneTBB's workers could not be joined at exit\n", stderr);
  }
} join_workers_at_exit;
}  // namespace

#include "flow/variational_refinement.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "geometry/warp.hpp"
#include "math/simd_dispatch.hpp"

namespace persona {

namespace {

// Image row i's first pixel of colour c, and how many of its pixels have that colour.
inline int colour_offset(int i, int c) {
  return (i + c) & 1;
}
inline int colour_count(int cols, int i, int c) {
  return (cols - colour_offset(i, c) + 1) / 2;
}

// A padded plane's border repeats its edge pixels (the derivatives see a replicated border,
// as OpenCV's Sobel with BORDER_REPLICATE).
void replicate_border(cv::Mat1f& p) {
  const int w = p.cols - 2, h = p.rows - 2;
  for (int r = 1; r <= h; ++r) p(r, 0) = p(r, 1), p(r, w + 1) = p(r, w);
  std::copy(p[1], p[1] + p.cols, p[0]);
  std::copy(p[h], p[h] + p.cols, p[h + 1]);
}

// d/dx and d/dy of a padded plane by central differences ([-1 0 1], OpenCV's Sobel of
// aperture 1), into the interiors of padded planes (null: not wanted).
PERSONA_SIMD_DISPATCH void central_differences(const cv::Mat1f& p, cv::Mat1f* dx, cv::Mat1f* dy) {
  const int w = p.cols - 2, h = p.rows - 2;
  for (int i = 1; i <= h; ++i) {
    const float* __restrict up = p[i - 1] + 1;
    const float* __restrict row = p[i] + 1;
    const float* __restrict down = p[i + 1] + 1;
    if (dx) {
      float* __restrict d = (*dx)[i] + 1;
      for (int j = 0; j < w; ++j) d[j] = row[j + 1] - row[j - 1];
    }
    if (dy) {
      float* __restrict d = (*dy)[i] + 1;
      for (int j = 0; j < w; ++j) d[j] = down[j] - up[j];
    }
  }
}

// The inverses of the data term's three normalisations, from the padded derivative planes.
PERSONA_SIMD_DISPATCH void inverse_norms(const cv::Mat1f* d[5], cv::Mat1f* inv[3], float zeta2) {
  const int w = d[0]->cols - 2, h = d[0]->rows - 2;
  for (int i = 1; i <= h; ++i) {
    const float* __restrict ix = (*d[0])[i] + 1;
    const float* __restrict iy = (*d[1])[i] + 1;
    const float* __restrict ixx = (*d[2])[i] + 1;
    const float* __restrict ixy = (*d[3])[i] + 1;
    const float* __restrict iyy = (*d[4])[i] + 1;
    float* __restrict n = (*inv[0])[i] + 1;
    float* __restrict nx = (*inv[1])[i] + 1;
    float* __restrict ny = (*inv[2])[i] + 1;
#pragma GCC ivdep
    for (int j = 0; j < w; ++j) {
      n[j] = 1 / (ix[j] * ix[j] + iy[j] * iy[j] + zeta2);
      nx[j] = 1 / (ixx[j] * ixx[j] + ixy[j] * ixy[j] + zeta2);
      ny[j] = 1 / (iyy[j] * iyy[j] + ixy[j] * ixy[j] + zeta2);
    }
  }
}

// A padded plain plane's interior into its checkerboard halves.
PERSONA_SIMD_DISPATCH void split(const cv::Mat1f& plain, cv::Mat1f half[2]) {
  const int h = plain.rows - 2, w = plain.cols - 2;
  for (int i = 0; i < h; ++i)
    for (int c = 0; c < 2; ++c) {
      const float* __restrict s = plain[i + 1] + 1 + colour_offset(i, c);
      float* __restrict d = half[c][i + 1] + 1;
      const int n = colour_count(w, i, c);
      for (int k = 0; k < n; ++k) d[k] = s[2 * k];
    }
}

// The planes of the checkerboard solve, each as its two halves (red: i + j even, black: odd),
// one element of zeros around each half: see VariationalRefinement::Planes.
using Halves = cv::Mat1f[2];

// Row pointers of one colour's row, at its first element, for each plane; and the other
// colour's neighbours. `side[k]` and `side[k + 1]` are the left and right neighbours of
// element k; `up[k]` and `down[k]` those above and below.
struct Neighbours {
  int r, off, o;
  const float* side(const Halves& p) const { return p[o][r] + off; }
  const float* up(const Halves& p) const { return p[o][r - 1] + 1; }
  const float* down(const Halves& p) const { return p[o][r + 1] + 1; }
};

}  // namespace

struct VariationalRefinement::Planes {
  // Fixed by the linearisation: the derivatives of the mean image (x, y, xx, xy, yy) and of
  // the difference (z, xz, yz), the inverses of the three normalisations (|grad I|^2 + zeta^2
  // for brightness constancy, of grad Ix and of grad Iy for gradient constancy), the
  // initial flow, and 1 where a pixel has a right and a lower neighbour (else 0).
  Halves ix, iy, iz, ixx, ixy, iyy, ixz, iyz, inv_n, inv_nx, inv_ny, fu, fv, has_right, has_down;
  // Per fixed-point iteration: the smoothness weights of each pixel's edges to its right
  // and lower neighbours, the system (diagonal inverted), and the increment solved for.
  Halves wh, wv, inv_a11, a12, inv_a22, b1, b2, du, dv;

  void create(cv::Size half_size) {
    for (Halves* p : {&ix,    &iy,      &iz,     &ixx,     &ixy, &iyy,       &ixz,      &iyz,
                      &inv_n, &inv_nx,  &inv_ny, &fu,      &fv,  &has_right, &has_down, &wh,
                      &wv,    &inv_a11, &a12,    &inv_a22, &b1,  &b2,        &du,       &dv})
      for (cv::Mat1f& m : *p) m = cv::Mat1f(half_size, 0.f);
  }
};

namespace {

using Planes = VariationalRefinement::Planes;

// The smoothness weights of the four edges of colour c's pixels on a row, each at the row's
// first element: its own to the right and below, its neighbours' from the left and above.
struct Edges {
  const float *right, *left, *down, *up;
};
Edges edges(const Planes& p, const Neighbours& nb, int c) {
  return {p.wh[c][nb.r] + 1, nb.side(p.wh), p.wv[c][nb.r] + 1, nb.up(p.wv)};
}

// Colour c's smoothness weights alpha/2 / sqrt(|grad u|^2 + |grad v|^2 + eps^2), by forward
// differences of the current flow (initial + increment), on the edges to the right and
// lower neighbours (0 where the image ends: a replicated border's difference).
PERSONA_SIMD_DISPATCH void weights(Planes& p, int c, int h, int w, float alpha2, float eps2) {
  for (int i = 0; i < h; ++i) {
    const Neighbours nb{i + 1, colour_offset(i, c), 1 - c};
    const int r = nb.r, n = colour_count(w, i, c);
    const float* __restrict fu = p.fu[c][r] + 1;
    const float* __restrict fv = p.fv[c][r] + 1;
    const float* __restrict du = p.du[c][r] + 1;
    const float* __restrict dv = p.dv[c][r] + 1;
    const float* __restrict fu_r = nb.side(p.fu) + 1;
    const float* __restrict fv_r = nb.side(p.fv) + 1;
    const float* __restrict du_r = nb.side(p.du) + 1;
    const float* __restrict dv_r = nb.side(p.dv) + 1;
    const float* __restrict fu_d = nb.down(p.fu);
    const float* __restrict fv_d = nb.down(p.fv);
    const float* __restrict du_d = nb.down(p.du);
    const float* __restrict dv_d = nb.down(p.dv);
    const float* __restrict right = p.has_right[c][r] + 1, * __restrict down = p.has_down[c][r] + 1;
    float* __restrict wh = p.wh[c][r] + 1, * __restrict wv = p.wv[c][r] + 1;
#pragma GCC ivdep
    for (int k = 0; k < n; ++k) {
      const float u = fu[k] + du[k], v = fv[k] + dv[k];
      const float ux = right[k] * (fu_r[k] + du_r[k] - u), vx = right[k] * (fv_r[k] + dv_r[k] - v);
      const float uy = down[k] * (fu_d[k] + du_d[k] - u), vy = down[k] * (fv_d[k] + dv_d[k] - v);
      const float weight = alpha2 / std::sqrt(ux * ux + vx * vx + uy * uy + vy * vy + eps2);
      wh[k] = right[k] * weight;
      wv[k] = down[k] * weight;
    }
  }
}

// Colour c's rows of a fixed-point iteration's system A (du, dv) = b: the data term
// linearised at the current increment, with its robust weights, plus the four smoothness
// edges (a weight of 0 where the image ends).
PERSONA_SIMD_DISPATCH void system(Planes& p, int c, int h, int w, const VariationalParams& vp) {
  const float zeta2 = vp.zeta * vp.zeta, eps2 = vp.epsilon * vp.epsilon;
  const float delta2 = vp.delta / 2, gamma2 = vp.gamma / 2;
  for (int i = 0; i < h; ++i) {
    const Neighbours nb{i + 1, colour_offset(i, c), 1 - c};
    const int r = nb.r, n = colour_count(w, i, c);
    const float* __restrict ix = p.ix[c][r] + 1;
    const float* __restrict iy = p.iy[c][r] + 1;
    const float* __restrict iz = p.iz[c][r] + 1;
    const float* __restrict ixx = p.ixx[c][r] + 1;
    const float* __restrict ixy = p.ixy[c][r] + 1;
    const float* __restrict iyy = p.iyy[c][r] + 1;
    const float* __restrict ixz = p.ixz[c][r] + 1, * __restrict iyz = p.iyz[c][r] + 1;
    const float* __restrict in = p.inv_n[c][r] + 1;
    const float* __restrict inx = p.inv_nx[c][r] + 1;
    const float* __restrict iny = p.inv_ny[c][r] + 1;
    const float* __restrict du = p.du[c][r] + 1, * __restrict dv = p.dv[c][r] + 1;
    const float* __restrict fu = p.fu[c][r] + 1, * __restrict fv = p.fv[c][r] + 1;
    const float* __restrict fu_s = nb.side(p.fu), * __restrict fv_s = nb.side(p.fv);
    const float* __restrict fu_u = nb.up(p.fu);
    const float* __restrict fv_u = nb.up(p.fv);
    const float* __restrict fu_d = nb.down(p.fu);
    const float* __restrict fv_d = nb.down(p.fv);
    const Edges e = edges(p, nb, c);
    const float* __restrict wr = e.right;
    const float* __restrict wl = e.left;
    const float* __restrict wd = e.down;
    const float* __restrict wu = e.up;
    float* __restrict ia11 = p.inv_a11[c][r] + 1;
    float* __restrict a12 = p.a12[c][r] + 1;
    float* __restrict ia22 = p.inv_a22[c][r] + 1;
    float* __restrict b1 = p.b1[c][r] + 1, * __restrict b2 = p.b2[c][r] + 1;
#pragma GCC ivdep
    for (int k = 0; k < n; ++k) {
      // Brightness constancy, normalised by the gradient's magnitude.
      const float rc = iz[k] + ix[k] * du[k] + iy[k] * dv[k];
      const float wc = delta2 / std::sqrt(rc * rc * in[k] + eps2) * in[k];
      float s11 = wc * (ix[k] * ix[k]) + zeta2, s12 = wc * (ix[k] * iy[k]),
            s22 = wc * (iy[k] * iy[k]) + zeta2;
      float t1 = -wc * (iz[k] * ix[k]), t2 = -wc * (iz[k] * iy[k]);
      // Gradient constancy, each component normalised by its own gradient.
      const float rx = ixz[k] + ixx[k] * du[k] + ixy[k] * dv[k];
      const float ry = iyz[k] + ixy[k] * du[k] + iyy[k] * dv[k];
      const float wg = gamma2 / std::sqrt(rx * rx * inx[k] + ry * ry * iny[k] + eps2);
      const float gx = wg * inx[k], gy = wg * iny[k];
      s11 += gx * (ixx[k] * ixx[k]) + gy * (ixy[k] * ixy[k]);
      s12 += gx * (ixx[k] * ixy[k]) + gy * (ixy[k] * iyy[k]);
      s22 += gx * (ixy[k] * ixy[k]) + gy * (iyy[k] * iyy[k]);
      t1 -= gx * (ixx[k] * ixz[k]) + gy * (ixy[k] * iyz[k]);
      t2 -= gx * (ixy[k] * ixz[k]) + gy * (iyy[k] * iyz[k]);
      // Smoothness: the edges pull the initial flow's differences in.
      const float sum = wl[k] + wr[k] + wu[k] + wd[k];
      t1 += wl[k] * (fu_s[k] - fu[k]) + wr[k] * (fu_s[k + 1] - fu[k]) + wu[k] * (fu_u[k] - fu[k]) +
            wd[k] * (fu_d[k] - fu[k]);
      t2 += wl[k] * (fv_s[k] - fv[k]) + wr[k] * (fv_s[k + 1] - fv[k]) + wu[k] * (fv_u[k] - fv[k]) +
            wd[k] * (fv_d[k] - fv[k]);
      ia11[k] = 1.f / (s11 + sum);
      a12[k] = s12;
      ia22[k] = 1.f / (s22 + sum);
      b1[k] = t1;
      b2[k] = t2;
    }
  }
}

// One SOR pass over colour c: each pixel from the other colour's (Gauss-Seidel in u, then v).
PERSONA_SIMD_DISPATCH void sor(Planes& p, int c, int h, int w, float omega) {
  for (int i = 0; i < h; ++i) {
    const Neighbours nb{i + 1, colour_offset(i, c), 1 - c};
    const int r = nb.r, n = colour_count(w, i, c);
    float* __restrict du = p.du[c][r] + 1, * __restrict dv = p.dv[c][r] + 1;
    const float* __restrict us = nb.side(p.du), * __restrict vs = nb.side(p.dv);
    const float* __restrict uu = nb.up(p.du);
    const float* __restrict vu = nb.up(p.dv);
    const float* __restrict ud = nb.down(p.du);
    const float* __restrict vd = nb.down(p.dv);
    const Edges e = edges(p, nb, c);
    const float* __restrict wr = e.right;
    const float* __restrict wl = e.left;
    const float* __restrict wd = e.down;
    const float* __restrict wu = e.up;
    const float* __restrict ia11 = p.inv_a11[c][r] + 1;
    const float* __restrict a12 = p.a12[c][r] + 1;
    const float* __restrict ia22 = p.inv_a22[c][r] + 1;
    const float* __restrict b1 = p.b1[c][r] + 1, * __restrict b2 = p.b2[c][r] + 1;
    // This colour's pixels depend only on the other colour's.
#pragma GCC ivdep
    for (int k = 0; k < n; ++k) {
      const float su = wl[k] * us[k] + wr[k] * us[k + 1] + wu[k] * uu[k] + wd[k] * ud[k];
      const float sv = wl[k] * vs[k] + wr[k] * vs[k + 1] + wu[k] * vu[k] + wd[k] * vd[k];
      const float u = du[k] + omega * ((su + b1[k] - dv[k] * a12[k]) * ia11[k] - du[k]);
      du[k] = u;
      dv[k] += omega * ((sv + b2[k] - u * a12[k]) * ia22[k] - dv[k]);
    }
  }
}

}  // namespace

VariationalRefinement::VariationalRefinement(const VariationalParams& params)
    : p_(params), planes_(std::make_unique<Planes>()) {}

VariationalRefinement::~VariationalRefinement() = default;

void VariationalRefinement::refine(const cv::Mat& from, const cv::Mat& to, cv::Mat2f& flow) {
  if (from.channels() != 1 || to.channels() != 1 || from.size() != flow.size() ||
      to.size() != flow.size() || (from.depth() != CV_8U && from.depth() != CV_32F) ||
      to.depth() != from.depth())
    throw std::invalid_argument(
        "variational refinement: two one-channel 8-bit or float images of the flow's size");
  const int h = flow.rows, w = flow.cols;
  if (h < 2 || w < 2) throw std::invalid_argument("variational refinement: at least 2 x 2");
  Planes& P = *planes_;
  const cv::Size padded(w + 2, h + 2);
  if (flow.size() != size_) {
    size_ = flow.size();
    P.create({(w + 1) / 2 + 2, h + 2});
    for (cv::Mat1f* m : {&mean_, &diff_, &dx_, &dy_, &dxx_, &dxy_, &dyy_, &dxz_, &dyz_, &inv_[0],
                         &inv_[1], &inv_[2], &u_, &v_, &right_, &down_})
      *m = cv::Mat1f(padded, 0.f);
    right_(cv::Rect(1, 1, w - 1, h)).setTo(1.f);
    down_(cv::Rect(1, 1, w, h - 1)).setTo(1.f);
    split(right_, P.has_right);
    split(down_, P.has_down);
  }

  // The linearisation: `to` warped by the initial flow, the mean of the two images (whose
  // derivatives the data term uses) and their difference.
  from.convertTo(from_f_, CV_32F);
  to.convertTo(to_f_, CV_32F);
  cv::remap(to_f_, warped_, map_from_displacement(flow), cv::noArray(), cv::INTER_LINEAR,
            cv::BORDER_REPLICATE);
  for (int i = 0; i < h; ++i) {
    const float *a = from_f_[i], *b = warped_[i];
    const cv::Vec2f* f = flow[i];
    float *mean = mean_[i + 1] + 1, *diff = diff_[i + 1] + 1, *u = u_[i + 1] + 1,
          *v = v_[i + 1] + 1;
    for (int j = 0; j < w; ++j) {
      mean[j] = 0.5f * a[j] + 0.5f * b[j];
      diff[j] = b[j] - a[j];
      u[j] = f[j][0], v[j] = f[j][1];
    }
  }
  replicate_border(mean_);
  replicate_border(diff_);
  central_differences(mean_, &dx_, &dy_);
  central_differences(diff_, &dxz_, &dyz_);
  replicate_border(dx_);
  replicate_border(dy_);
  central_differences(dx_, &dxx_, &dxy_);
  central_differences(dy_, nullptr, &dyy_);
  const cv::Mat1f* derivatives[5] = {&dx_, &dy_, &dxx_, &dxy_, &dyy_};
  cv::Mat1f* inverses[3] = {&inv_[0], &inv_[1], &inv_[2]};
  inverse_norms(derivatives, inverses, p_.zeta * p_.zeta);
  split(dx_, P.ix), split(dy_, P.iy), split(diff_, P.iz);
  split(dxx_, P.ixx), split(dxy_, P.ixy), split(dyy_, P.iyy);
  split(dxz_, P.ixz), split(dyz_, P.iyz);
  split(inv_[0], P.inv_n), split(inv_[1], P.inv_nx), split(inv_[2], P.inv_ny);
  split(u_, P.fu), split(v_, P.fv);

  // Lagged fixed-point iterations on the increment, each solved by red-black SOR.
  for (Halves* d : {&P.du, &P.dv})
    for (cv::Mat1f& m : *d) m.setTo(0.f);
  const float alpha2 = p_.alpha / 2, eps2 = p_.epsilon * p_.epsilon;
  for (int it = 0; it < p_.fixed_point_iterations; ++it) {
    for (int c = 0; c < 2; ++c) weights(P, c, h, w, alpha2, eps2);
    for (int c = 0; c < 2; ++c) system(P, c, h, w, p_);
    for (int sweep = 0; sweep < p_.sor_iterations; ++sweep)
      for (int c = 0; c < 2; ++c) sor(P, c, h, w, p_.omega);
  }
  for (int i = 0; i < h; ++i)
    for (int c = 0; c < 2; ++c) {
      const int off = colour_offset(i, c), n = colour_count(w, i, c);
      const float *du = P.du[c][i + 1] + 1, *dv = P.dv[c][i + 1] + 1;
      cv::Vec2f* f = flow[i] + off;
      for (int k = 0; k < n; ++k) f[2 * k] += cv::Vec2f(du[k], dv[k]);
    }
}

}  // namespace persona

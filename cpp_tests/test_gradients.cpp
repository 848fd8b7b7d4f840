// Gradients against Eigen: central differences (Eigen::NumericalDiff) of the model energy against
// epi_tissue_forces, and an independent implementation of U_b with Eigen's AutoDiff against the library's
// bending force; the hard cases of issue 4, and the invariants.
//
// Step size: NumericalDiff's central scheme steps h = sqrt(epsfcn) |y_j|; the functor's inputs are
// y = 1 + (r - r0), so with epsfcn = 1e-12 every coordinate is stepped by h = 1e-6 CD. The truncation error
// is O(h^2 |U'''|) and the round-off O(1e-16 |U| / h), both far below the 1e-6 bound for |G_j| > 0.01.
#include <Eigen/Dense>
#include <unsupported/Eigen/AutoDiff>
#include <unsupported/Eigen/NumericalDiff>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <vector>

#include "check.hpp"
#include "epithelium.hpp"

namespace {

constexpr double kPi = 3.14159265358979323846;

/// U_s + U_b as a function of the coordinates of the chosen nodes, for Eigen::NumericalDiff.
struct EnergyFunctor {
  typedef double Scalar;
  enum { InputsAtCompileTime = Eigen::Dynamic, ValuesAtCompileTime = 1 };
  typedef Eigen::VectorXd InputType;
  typedef Eigen::Matrix<double, 1, 1> ValueType;
  typedef Eigen::Matrix<double, 1, Eigen::Dynamic> JacobianType;

  epi::Tissue* t = nullptr;
  std::vector<double> r0;        // base positions, 3n
  std::vector<size_t> coord;     // which entries of r vary
  int inputs() const { return (int)coord.size(); }
  int values() const { return 1; }
  int operator()(const InputType& y, ValueType& u) const {
    std::vector<double> r = r0;
    for (size_t c = 0; c < coord.size(); ++c) r[coord[c]] = r0[coord[c]] + (y[(Eigen::Index)c] - 1.0);
    t->set_positions(r);
    std::array<double, 2> e = t->energy();
    u(0) = e[0] + e[1];
    return 0;
  }
};

/// The cell coordinates of a tissue (ghosts feel forces that are not an energy gradient).
std::vector<size_t> cell_coords(const epi::Tissue& t) {
  std::vector<int32_t> k = t.kinds();
  std::vector<size_t> c;
  for (size_t i = 0; i < k.size(); ++i)
    if (k[i] != EPI_GHOST)
      for (size_t d = 0; d < 3; ++d) c.push_back(3 * i + d);
  return c;
}

/// max |F_fd - F| / max(max |F|, 1) over `coords`, with F = epi_tissue_forces; restores the positions.
double fd_relative_error(epi::Tissue& t, const std::vector<size_t>& coords) {
  EnergyFunctor f;
  f.t = &t;
  f.r0 = t.positions();
  f.coord = coords;
  std::vector<double> force = t.forces();
  Eigen::NumericalDiff<EnergyFunctor, Eigen::Central> nd(f, 1e-12);
  Eigen::VectorXd y = Eigen::VectorXd::Ones((Eigen::Index)coords.size());
  EnergyFunctor::JacobianType jac(1, (Eigen::Index)coords.size());
  nd.df(y, jac);
  t.set_positions(f.r0);
  double worst = 0.0, scale = 1.0;
  for (size_t c = 0; c < coords.size(); ++c) scale = std::max(scale, std::fabs(force[coords[c]]));
  for (size_t c = 0; c < coords.size(); ++c)
    worst = std::max(worst, std::fabs(-jac(0, (Eigen::Index)c) - force[coords[c]]));
  return worst / scale;
}

/// The smallest |G_j| over the surface vertices.
double min_abs_g(const epi::Tissue& t) {
  auto ga = t.curvature();
  double m = INFINITY;
  for (size_t i = 0; i < ga.first.size(); ++i)
    if (ga.second[i] > 0.0) m = std::min(m, std::fabs(ga.first[i]));
  return m;
}

/// The distance of the cell-cell edge lengths from the spring cutoff (where U_s jumps).
double cutoff_clearance(const epi::Tissue& t, double cutoff) {
  std::vector<uint32_t> e = t.edges();
  std::vector<int32_t> s = t.edge_shifts();
  std::vector<double> r = t.positions();
  std::vector<int32_t> k = t.kinds();
  auto b = t.box();
  double m = INFINITY;
  for (size_t q = 0; q < e.size() / 2; ++q) {
    uint32_t i = e[2 * q], j = e[2 * q + 1];
    if (k[i] == EPI_GHOST || k[j] == EPI_GHOST) continue;
    double dx = r[3 * j] + s[2 * q] * b[0] - r[3 * i], dy = r[3 * j + 1] + s[2 * q + 1] * b[1] - r[3 * i + 1],
           dz = r[3 * j + 2] - r[3 * i + 2];
    m = std::min(m, std::fabs(std::sqrt(dx * dx + dy * dy + dz * dz) - cutoff));
  }
  return m;
}

/// An independent U_b = sum_j beta |G_j|^alpha over the surface triangles, on any scalar type (AutoDiff).
/// Triangles are rebuilt from node indices by the minimum image relative to their first vertex.
template <class S>
S bending_energy(const std::vector<S>& x, const std::vector<uint32_t>& tri, std::array<double, 2> box, double beta,
                 double alpha) {
  using std::atan2;
  using std::pow;
  using std::sqrt;
  size_t n = x.size() / 3;
  std::vector<S> phi(n, S(0.0)), area(n, S(0.0));
  auto value = [](const S& v) -> double {
    if constexpr (std::is_same<S, double>::value) return v; else return v.value();
  };
  for (size_t q = 0; q + 2 < tri.size(); q += 3) {
    uint32_t v[3] = {tri[q], tri[q + 1], tri[q + 2]};
    S p[3][3];
    for (int c = 0; c < 3; ++c)
      for (int d = 0; d < 3; ++d) {
        p[c][d] = x[3 * v[c] + d];
        if (d < 2 && c > 0) p[c][d] = p[c][d] - box[d] * std::round((value(x[3 * v[c] + d]) - value(x[3 * v[0] + d])) / box[d]);
      }
    S ar(0.0);
    for (int c = 0; c < 3; ++c) {
      const S* a = p[c];
      const S* b = p[(c + 1) % 3];
      const S* e = p[(c + 2) % 3];
      S u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w[3] = {e[0] - a[0], e[1] - a[1], e[2] - a[2]};
      S cr[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
      S cn = sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]);
      phi[v[c]] = phi[v[c]] + atan2(cn, u[0] * w[0] + u[1] * w[1] + u[2] * w[2]);
      if (c == 0) ar = cn / 2.0;
    }
    for (int c = 0; c < 3; ++c) area[v[c]] = area[v[c]] + ar / 3.0;
  }
  S u(0.0);
  for (size_t j = 0; j < n; ++j) {
    if (value(area[j]) <= 0.0) continue;
    S g = (2.0 * kPi - phi[j]) / area[j];
    u = u + beta * pow(value(g) < 0 ? S(-g) : g, alpha);
  }
  return u;
}

epi::Params params_with(double alpha, double beta = 4.0, double k = 20.0, double k_ghost = 15.0) {
  epi::Params p;
  p.set("alpha", alpha).set("beta", beta).set("k", k).set("k_ghost", k_ghost);
  return p;
}

/// Runs the finite-difference check on random perturbed [6,6,2,1] tissues until `want` have every |G_j|
/// above 1e-3 and every cell-cell edge 1e-5 away from the cutoff (where U_s jumps); returns the worst
/// relative error. Seeds are tried in order, so the selection is deterministic.
double fd_on_random_tissues(int want, const epi::Params& p, int* tested) {
  double worst = 0.0;
  *tested = 0;
  for (uint64_t seed = 1; *tested < want && seed < (uint64_t)(20 * want); ++seed) {
    epi::Tissue t = epi::Tissue::lattice(6, 6, 2, 1, {0.25, 0.25, 0.25}, p, seed);
    if (min_abs_g(t) < 1e-3 || cutoff_clearance(t, p.get("cutoff")) < 1e-5) continue;
    worst = std::max(worst, fd_relative_error(t, cell_coords(t)));
    ++*tested;
  }
  return worst;
}

}  // namespace

TEST(forces_match_central_differences_on_200_random_tissues) {
  int tested = 0;
  double worst = fd_on_random_tissues(200, epi::Params(), &tested);
  std::printf("  central differences, 200 perturbed [6,6,2,1] tissues: worst relative error %.3e\n", worst);
  CHECK_EQ(tested, 200);
  CHECK(worst <= 1e-6);
}

TEST(forces_match_central_differences_for_each_alpha) {
  for (double alpha : {1.01, 1.25, 1.5, 2.0}) {
    int tested = 0;
    double worst = fd_on_random_tissues(10, params_with(alpha), &tested);
    std::printf("  alpha = %.2f: worst relative error %.3e over %d tissues\n", alpha, worst, tested);
    CHECK_EQ(tested, 10);
    CHECK(worst <= 1e-6);
  }
}

TEST(bending_force_matches_eigen_autodiff) {
  typedef Eigen::AutoDiffScalar<Eigen::VectorXd> AD;
  double worst = 0.0, worst_energy = 0.0;
  for (double alpha : {1.01, 1.25, 1.5, 2.0}) {
    for (uint64_t seed = 1; seed <= 5; ++seed) {
      // k = k_ghost = 0: the model force is the bending force alone.
      epi::Tissue t = epi::Tissue::lattice(6, 6, 2, 1, {0.25, 0.25, 0.25}, params_with(alpha, 4.0, 0.0, 0.0), seed);
      std::vector<double> r = t.positions();
      std::vector<uint32_t> tri = t.surface();
      size_t m = r.size();
      std::vector<AD> x(m);
      for (size_t c = 0; c < m; ++c) x[c] = AD(r[c], (Eigen::Index)m, (Eigen::Index)c);
      AD u = bending_energy(x, tri, t.box(), 4.0, alpha);
      std::vector<double> f = t.forces();
      double scale = u.derivatives().cwiseAbs().maxCoeff();
      for (size_t c = 0; c < m; ++c) worst = std::max(worst, std::fabs(f[c] + u.derivatives()[(Eigen::Index)c]) / scale);
      double ub = t.energy()[1];
      worst_energy = std::max(worst_energy, std::fabs(ub - u.value()) / std::fabs(u.value()));
    }
  }
  std::printf("  AutoDiff: worst relative force difference %.3e, energy %.3e\n", worst, worst_energy);
  CHECK(worst <= 1e-10);
  CHECK(worst_energy <= 1e-12);
}

namespace {

/// The flat [8,10,2,1] lattice with its epithelial node nearest (x, y) returned in *node.
epi::Tissue flat_lattice(const epi::Params& p, double x, double y, size_t* node, double compress = 1.0) {
  epi::Tissue base = epi::Tissue::lattice(8, 10, 2, 1, {0, 0, 0}, p);
  std::vector<double> r = base.positions();
  std::vector<int32_t> k = base.kinds();
  auto b = base.box();
  for (size_t i = 0; i < r.size(); i += 3) {
    r[i] *= compress;
    r[i + 1] *= compress;
  }
  epi::Tissue t = epi::Tissue::from_nodes(r, k, b[0] * compress, b[1] * compress, p);
  double best = INFINITY;
  for (size_t i = 0; i < k.size(); ++i) {
    if (k[i] != EPI_EPITHELIAL) continue;
    double d = std::hypot(r[3 * i] - x * compress, r[3 * i + 1] - y * compress);
    if (d < best) best = d, *node = i;
  }
  return t;
}

/// The coordinates of `node` and its neighbours (where the configuration is not flat).
std::vector<size_t> coords_near(const epi::Tissue& t, size_t node) {
  std::vector<uint32_t> e = t.edges();
  std::vector<int32_t> k = t.kinds();
  std::vector<size_t> c;
  std::vector<size_t> nodes = {node};
  for (size_t q = 0; q < e.size(); q += 2) {
    if (e[q] == node) nodes.push_back(e[q + 1]);
    if (e[q + 1] == node) nodes.push_back(e[q]);
  }
  std::sort(nodes.begin(), nodes.end());
  nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
  for (size_t i : nodes)
    if (k[i] != EPI_GHOST)
      for (size_t d = 0; d < 3; ++d) c.push_back(3 * i + d);
  return c;
}

}  // namespace

TEST(hard_case_calibration_element_compressed) {
  // The flat sheet compressed to C = 0.7 in x and y, one epithelial cell raised by dz = 0.3 (no remesh):
  // the supplement's hexagonal element inside a periodic tissue.
  size_t c = 0;
  epi::Tissue t = flat_lattice(epi::Params(), 4.0, 4.3, &c, 0.7);
  std::vector<double> r = t.positions();
  r[3 * c + 2] += 0.3;
  t.set_positions(r);
  double err = fd_relative_error(t, coords_near(t, c));
  std::printf("  calibration element C = 0.7, dz = 0.3: relative error %.3e\n", err);
  CHECK(err <= 1e-6);
}

TEST(hard_case_triangles_with_angles_under_one_degree) {
  // Move an epithelial cell almost onto the segment between two of its neighbours (no remesh): its
  // triangles then have angles well under one degree.
  size_t c = 0;
  epi::Tissue t = flat_lattice(epi::Params(), 4.0, 4.3, &c);
  std::vector<double> r = t.positions();
  // 99.6% of the way to the midpoint of its consecutive neighbours at (1, 0) and (1/2, sqrt3/2).
  r[3 * c + 0] += 0.996 * 0.75;
  r[3 * c + 1] += 0.996 * 0.4330127018922193;
  r[3 * c + 2] += 0.002;
  t.set_positions(r);
  std::vector<uint32_t> tri = t.surface();
  double smallest = kPi;
  for (size_t q = 0; q < tri.size(); q += 3) {
    if (tri[q] != c && tri[q + 1] != c && tri[q + 2] != c) continue;
    for (int a = 0; a < 3; ++a) {
      const double* p0 = &r[3 * tri[q + a]];
      const double* p1 = &r[3 * tri[q + (a + 1) % 3]];
      const double* p2 = &r[3 * tri[q + (a + 2) % 3]];
      Eigen::Vector3d u(p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]), v(p2[0] - p0[0], p2[1] - p0[1], p2[2] - p0[2]);
      smallest = std::min(smallest, std::atan2(u.cross(v).norm(), u.dot(v)));
    }
  }
  std::printf("  smallest angle %.4f degrees\n", smallest * 180 / kPi);
  CHECK(smallest < kPi / 180);
  double err = fd_relative_error(t, coords_near(t, c));
  std::printf("  thin triangles: relative error %.3e\n", err);
  CHECK(err <= 1e-6);
}

TEST(hard_case_tall_spike) {
  size_t c = 0;
  epi::Tissue t = flat_lattice(epi::Params(), 4.0, 4.3, &c);
  std::vector<double> r = t.positions();
  r[3 * c + 2] += 1.0;
  t.set_positions(r);
  double err = fd_relative_error(t, coords_near(t, c));
  std::printf("  spike dz = 1: relative error %.3e\n", err);
  CHECK(err <= 1e-6);
}

TEST(hard_case_flat_vertices_have_zero_curvature_and_force) {
  // Every vertex of the flat sheet has G = 0 exactly in exact arithmetic: sgn(0) = 0 gives no bending
  // force, and nothing is NaN.
  size_t c = 0;
  epi::Tissue t = flat_lattice(epi::Params(), 4.0, 4.3, &c);
  auto ga = t.curvature();
  double gmax = 0.0;
  for (size_t i = 0; i < ga.first.size(); ++i) gmax = std::max(gmax, std::fabs(ga.first[i]));
  std::vector<double> f = t.forces();
  double fmax = 0.0;
  bool finite = true;
  for (double v : f) fmax = std::max(fmax, std::fabs(v)), finite = finite && std::isfinite(v);
  CHECK(finite);
  CHECK(gmax < 1e-12);
  CHECK(fmax < 1e-12);
  CHECK(t.energy()[1] < 1e-12);
}

TEST(hard_case_nodes_straddling_the_periodic_boundary) {
  // The same tissue with nodes shifted by whole periods and remeshed (the connectivity is rebuilt from
  // wrapped copies and expressed in the frame of the stored, unwrapped positions), and with all nodes
  // translated across the boundary without remeshing: same energies and forces, and the FD check holds.
  epi::Tissue t = epi::Tissue::lattice(6, 6, 2, 1, {0.25, 0.25, 0.25}, epi::Params(), 11);
  auto b = t.box();
  std::vector<double> r = t.positions();
  std::vector<double> f0 = t.forces();
  auto e0 = t.energy();
  std::vector<double> s = r;
  for (size_t i = 0; i < s.size(); i += 3) {
    s[i] += (i % 2 ? -b[0] : b[0]);
    s[i + 1] -= ((i / 3) % 3 == 0 ? b[1] : 0.0);
  }
  t.set_positions(s);
  t.remesh();
  std::vector<double> f1 = t.forces();
  auto e1 = t.energy();
  double d = 0.0;
  for (size_t i = 0; i < f0.size(); ++i) d = std::max(d, std::fabs(f0[i] - f1[i]));
  CHECK(d < 1e-9);
  CHECK_NEAR(e0[0] + e0[1], e1[0] + e1[1], 1e-9);
  t.set_positions(r);
  t.remesh();
  // Translate by (0.3, -0.2, 0.1): nodes near x = 0 and y = 0 now lie outside the box.
  std::vector<double> tr = r;
  for (size_t i = 0; i < tr.size(); i += 3) tr[i] += 0.3, tr[i + 1] -= 0.2, tr[i + 2] += 0.1;
  t.set_positions(tr);
  std::vector<double> f2 = t.forces();
  double dt = 0.0;
  for (size_t i = 0; i < f0.size(); ++i) dt = std::max(dt, std::fabs(f0[i] - f2[i]));
  CHECK(dt < 1e-9);  // translation invariance
  if (min_abs_g(t) > 0.01) {
    double err = fd_relative_error(t, cell_coords(t));
    CHECK(err <= 1e-6);
  }
}

namespace {

/// Whether every edge of the triangles is in exactly two of them (a closed surface).
bool closed_surface(const std::vector<uint32_t>& tri) {
  std::map<std::pair<uint32_t, uint32_t>, int> count;
  for (size_t q = 0; q < tri.size(); q += 3)
    for (int a = 0; a < 3; ++a) {
      uint32_t i = tri[q + a], j = tri[q + (a + 1) % 3];
      ++count[{std::min(i, j), std::max(i, j)}];
    }
  for (auto& kv : count)
    if (kv.second != 2) return false;
  return true;
}

}  // namespace

TEST(invariant_gauss_bonnet_on_the_periodic_surface) {
  // On a closed periodic surface (a torus) the angle defects K_j = G_j A_j sum to zero. With a 0.1
  // perturbation S^E stays closed (with 0.25 ghosts can open holes in it; those are skipped and counted).
  int closed = 0;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    epi::Tissue t = epi::Tissue::lattice(8, 10, 2, 1, {0.1, 0.1, 0.1}, epi::Params(), seed);
    std::vector<uint32_t> tri = t.surface();
    if (!closed_surface(tri)) continue;
    ++closed;
    CHECK_EQ(tri.size(), (size_t)(3 * 2 * 8 * 10));
    auto ga = t.curvature();
    double sum = 0.0, mag = 0.0;
    for (size_t i = 0; i < ga.first.size(); ++i) sum += ga.first[i] * ga.second[i], mag += std::fabs(ga.first[i] * ga.second[i]);
    CHECK(mag > 0.1);  // the sheet is really curved
    CHECK(std::fabs(sum) < 1e-10);
  }
  std::printf("  Gauss-Bonnet checked on %d closed surfaces of 20\n", closed);
  CHECK(closed >= 15);
}

TEST(invariant_flat_lattices_feel_no_force) {
  for (auto size : std::vector<std::array<uint32_t, 4>>{{8, 10, 2, 1}, {12, 14, 3, 1}, {6, 6, 3, 2}}) {
    epi::Tissue t = epi::Tissue::lattice(size[0], size[1], size[2], size[3]);
    std::vector<double> f = t.forces();
    double fmax = 0.0;
    for (double v : f) fmax = std::max(fmax, std::fabs(v));
    CHECK(fmax < 1e-12);
  }
}

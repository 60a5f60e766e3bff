// Cable tracing (the paper's tracing step): local PCA within 15 mm marks tube points
// (lambda1 / lambda2 > 2.5); tube points whose cable directions agree grow into segments; each
// segment is ordered into a centre line; segments are linked end to end across the gaps that
// crossings leave; one cubic spline is fitted per linked cable. Everything else is an obstacle.
//
// Two additions to the paper make crossings at shallow angles safe. PCA alone only flags a
// crossing whose cables meet steeply: two lines at 40 degrees still give lambda1 / lambda2 ~ 7.5,
// and their PCA direction is the bisector, which would merge both cables into one segment.
// So (1) a tube point's direction comes from the chords of its neighbourhood that lie in a
// cone around the direction itself (a mode, not an average: the other cable falls outside the
// cone), and (2) a tube point through which a second line of points passes, on both sides, is
// a crossing and becomes an obstacle, like the PCA-flagged crossings.
//
// Limits: cables crossing at under ~35 degrees, or lying parallel closer than group_radius
// surface to surface, merge into one cable; crossings closer together than max_gap along a
// cable can leave a gap too long to bridge (the cable then comes out in pieces). A cable whose
// centre line is shorter than min_cable_length, or than 4 points, is dropped: its points become
// obstacles, so every cable has a spline.
#pragma once

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <numeric>
#include <queue>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "tabgrasp/kdtree.hpp"
#include "tabgrasp/spline.hpp"
#include "tabgrasp/types.hpp"

namespace tabgrasp {

namespace detail {
inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kRadiansPerDegree = kPi / 180.0;
}  // namespace detail

template <typename Scalar>
struct TracingOptions {
  Scalar radius = Scalar(0.015);  ///< local PCA neighbourhood, metres (the paper: 15 mm)
  Scalar ratio = Scalar(2.5);     ///< lambda1 / lambda2 above which a point is a tube point
  int min_neighbours = 10;        ///< fewer points within `radius` (itself included): obstacle
  /// Cross-section scale of a cable, metres: a point's anchor is the centroid of its slab of
  /// this radius, and chords shorter than it (dominated by the tube's thickness) are ignored.
  Scalar core_radius = Scalar(0.003);
  /// Half-angle of the chord cone that estimates a point's cable direction, radians. Wide
  /// enough that a bend of radius radius / (2 tan(cone_angle)) (16 mm) keeps both arms inside.
  Scalar cone_angle = Scalar(25 * detail::kRadiansPerDegree);
  /// Half-angle of the cones that count the points on a point's own line and on a second line
  /// through it, radians.
  Scalar crossing_cone_angle = Scalar(15 * detail::kRadiansPerDegree);
  /// A second line through a point with both of its sides holding this share of the own line's
  /// points makes the point a crossing (an obstacle).
  Scalar crossing_share = Scalar(0.25);
  /// Tube points this close (metres) with agreeing directions belong to one segment. Above the
  /// point spacing along a cable (1 mm ray samples), below the 6 mm surface gap between cables
  /// 8 mm apart.
  Scalar group_radius = Scalar(0.003);
  /// |cos| of the angle between two points' directions for them to join (0.9: 26 degrees;
  /// curvature changes a cable's direction by < 9 degrees over 3 mm at a 20 mm bend radius).
  Scalar direction_agreement = Scalar(0.9);
  int min_segment_points = 10;    ///< smaller segments are obstacles
  Scalar max_gap = Scalar(0.03);  ///< longest bridge between two segment ends, metres
  /// Largest angle between an end tangent and the bridge, or between the two end tangents.
  Scalar max_link_angle = Scalar(35 * detail::kRadiansPerDegree);
  Scalar tangent_window = Scalar(0.01);    ///< centre-line length that gives an end's tangent
  Scalar spacing = Scalar(0.002);          ///< centre-line point spacing, metres
  Scalar min_cable_length = Scalar(0.01);  ///< shorter cables are dropped (to obstacles)
  std::int64_t max_points = 1000000;       ///< bound on the input (and on any centre line's length)
};

/// What the per-point analysis made of a point.
enum class PointKind : std::uint8_t {
  kSparse = 0,    ///< fewer than min_neighbours points within radius
  kSpread = 1,    ///< lambda1 / lambda2 <= ratio: a generic obstacle
  kCrossing = 2,  ///< tube by PCA, but a second line of points passes through it
  kTube = 3,
};

template <typename Scalar>
struct TracedCable {
  Points3<Scalar> centerline;         ///< (M, 3) ordered, evenly spaced at about `spacing`
  CubicSpline3<Scalar> spline;        ///< fitted to `centerline`
  std::vector<std::int64_t> indices;  ///< input points assigned to the cable, ascending
  int segments = 1;                   ///< tube segments linked into it
};

template <typename Scalar>
struct TracingResult {
  /// By decreasing point count; each oriented so that its first centre-line point is
  /// lexicographically (x, y, z) below its last.
  std::vector<TracedCable<Scalar>> cables;
  std::vector<int> labels;                     ///< (N) cable index, or -1 for an obstacle
  std::vector<std::int64_t> obstacle_indices;  ///< ascending: the points labelled -1
  Points3<Scalar> eigenvalues;                 ///< (N, 3) of the local covariance, descending
  Points3<Scalar> directions;     ///< (N, 3) unit cable direction (PCA major axis off tubes)
  std::vector<Scalar> linearity;  ///< (N) lambda1 / lambda2 (inf when lambda2 = 0 < lambda1)
  std::vector<PointKind> kinds;   ///< (N)
};

namespace detail {

template <typename Scalar>
struct PrincipalAxes {
  Vector3<Scalar> eigenvalues;  // descending, clamped at 0
  Vector3<Scalar> major;
};

/// Flips `v` so that its largest-magnitude component is positive: the same line always gets
/// the same vector, whatever sign the solver returned.
template <typename Scalar>
Vector3<Scalar> canonicalSign(const Vector3<Scalar>& v) {
  Eigen::Index largest;
  v.cwiseAbs().maxCoeff(&largest);
  return v(largest) < Scalar(0) ? Vector3<Scalar>(-v) : v;
}

template <typename Scalar>
PrincipalAxes<Scalar> principalAxes(const Matrix3<Scalar>& covariance) {
  Eigen::SelfAdjointEigenSolver<Matrix3<Scalar>> solver(covariance);
  PrincipalAxes<Scalar> axes;
  for (int k = 0; k < 3; ++k)
    axes.eigenvalues(k) = std::max(solver.eigenvalues()(2 - k), Scalar(0));
  axes.major = canonicalSign<Scalar>(solver.eigenvectors().col(2));
  return axes;
}

/// Population covariance (divided by n) of the points `indices`, about their centroid.
template <typename Scalar, typename Cloud, typename Index>
Matrix3<Scalar> covarianceOf(const Cloud& cloud, const std::vector<Index>& indices) {
  Vector3<Scalar> mean = Vector3<Scalar>::Zero();
  for (Index j : indices) mean += cloud.row(j).transpose();
  mean /= Scalar(indices.size());
  Matrix3<Scalar> covariance = Matrix3<Scalar>::Zero();
  for (Index j : indices) {
    const Vector3<Scalar> offset = cloud.row(j).transpose() - mean;
    covariance.noalias() += offset * offset.transpose();
  }
  return covariance / Scalar(indices.size());
}

template <typename Scalar>
Scalar linearityOf(const Vector3<Scalar>& eigenvalues) {
  if (eigenvalues(1) > Scalar(0)) return eigenvalues(0) / eigenvalues(1);
  return eigenvalues(0) > Scalar(0) ? std::numeric_limits<Scalar>::infinity() : Scalar(0);
}

/// Chords from a point's anchor to its neighbours: offsets and their unit directions.
template <typename Scalar>
struct Chords {
  std::vector<Vector3<Scalar>> offsets;
  std::vector<Vector3<Scalar>> units;
  void clear() { offsets.clear(), units.clear(); }
};

/// Cable direction at an anchor: the chords within `cos_cone` of +d and of -d; the new d joins
/// the centroid of the backward ones to that of the forward ones (the anchor stands in for an
/// empty side). On an arc both sides bend the same way, so the difference stays tangent where
/// a line through the anchor would drift to a secant. Starting near one cable of a crossing,
/// the other cable stays outside the cone. Bounded: 32 updates.
template <typename Scalar>
Vector3<Scalar> coneDirection(const Chords<Scalar>& chords, const std::vector<int>& subset,
                              Vector3<Scalar> d, Scalar cos_cone) {
  for (int iteration = 0; iteration < 32; ++iteration) {
    Vector3<Scalar> forward = Vector3<Scalar>::Zero(), backward = Vector3<Scalar>::Zero();
    int n_forward = 0, n_backward = 0;
    for (int c : subset) {
      const Scalar cosine = chords.units[c].dot(d);
      if (cosine >= cos_cone) {
        forward += chords.offsets[c], ++n_forward;
      } else if (cosine <= -cos_cone) {
        backward += chords.offsets[c], ++n_backward;
      }
    }
    if (n_forward + n_backward == 0) break;
    if (n_forward > 0) forward /= Scalar(n_forward);
    if (n_backward > 0) backward /= Scalar(n_backward);
    Vector3<Scalar> next = forward - backward;
    const Scalar norm = next.norm();
    if (!(norm > Scalar(0))) break;
    next /= norm;
    if (next.dot(d) < Scalar(0)) next = -next;
    const bool converged = next.dot(d) >= Scalar(1) - Scalar(1e-12);
    d = next;
    if (converged) break;
  }
  return d;
}

/// Counts the chords of `subset` within `cos_cone` of +d and of -d.
template <typename Scalar>
std::pair<int, int> coneCounts(const Chords<Scalar>& chords, const std::vector<int>& subset,
                               const Vector3<Scalar>& d, Scalar cos_cone) {
  int forward = 0, backward = 0;
  for (int c : subset) {
    const Scalar cosine = chords.units[c].dot(d);
    forward += cosine >= cos_cone;
    backward += cosine <= -cos_cone;
  }
  return {forward, backward};
}

/// Direction and crossing test of one tube point; `neighbours` lie within options.radius.
template <typename Scalar, typename Cloud>
std::pair<Vector3<Scalar>, bool> tubeDirection(const Cloud& cloud, Eigen::Index point,
                                               const std::vector<std::uint32_t>& neighbours,
                                               const Vector3<Scalar>& pca_direction,
                                               const TracingOptions<Scalar>& options,
                                               Chords<Scalar>* chords, std::vector<int>* all,
                                               std::vector<int>* rest) {
  const Vector3<Scalar> p = cloud.row(point).transpose();
  // The slab of the cable's cross-section through p: its centroid lies on the centre line,
  // where chords to the neighbours are symmetric about the tangent (from a surface point
  // they are not: on the outside of a bend the tangent leaves the tube).
  Vector3<Scalar> anchor = Vector3<Scalar>::Zero();
  int in_slab = 0;
  const Scalar core_squared = options.core_radius * options.core_radius;
  for (std::uint32_t j : neighbours) {
    const Vector3<Scalar> offset = cloud.row(j).transpose() - p;
    if (offset.squaredNorm() <= core_squared &&
        std::abs(offset.dot(pca_direction)) <= Scalar(0.5) * options.core_radius) {
      anchor += offset, ++in_slab;
    }
  }
  anchor = p + anchor / Scalar(std::max(in_slab, 1));
  chords->clear();
  for (std::uint32_t j : neighbours) {
    const Vector3<Scalar> offset = cloud.row(j).transpose() - anchor;
    const Scalar length = offset.norm();
    if (length < options.core_radius) continue;
    chords->offsets.push_back(offset);
    chords->units.push_back(offset / length);
  }
  all->resize(chords->offsets.size());
  std::iota(all->begin(), all->end(), 0);
  const Scalar cos_cone = std::cos(options.cone_angle);
  const Scalar cos_count = std::cos(options.crossing_cone_angle);
  const Vector3<Scalar> direction = coneDirection(*chords, *all, pca_direction, cos_cone);

  // Crossing test: fit a second line to the chords off the own line, from their principal
  // orientation, and count its points on each side. A cable merely passing nearby holds
  // points on one side of any line through p; one crossing at p holds them on both.
  const auto [forward, backward] = coneCounts(*chords, *all, direction, cos_count);
  const int own = forward + backward;
  rest->clear();
  Matrix3<Scalar> orientation = Matrix3<Scalar>::Zero();
  for (int c : *all) {
    if (std::abs(chords->units[c].dot(direction)) < cos_count) {
      rest->push_back(c);
      orientation.noalias() += chords->units[c] * chords->units[c].transpose();
    }
  }
  bool crossing = false;
  // Both sides of a second line hold at most rest / 2 chords each: too few rest chords
  // settle the test without fitting that line (the common case, a clean tube).
  const bool possible = Scalar(rest->size()) >= options.crossing_share * Scalar(own);
  if (possible && rest->size() >= 4 && own > 0) {
    Eigen::SelfAdjointEigenSolver<Matrix3<Scalar>> solver(orientation);
    const Vector3<Scalar> start = solver.eigenvectors().col(2);
    const Vector3<Scalar> second = coneDirection(*chords, *rest, start, cos_cone);
    const auto [ahead, behind] = coneCounts(*chords, *rest, second, cos_count);
    const int two_sided = std::min(ahead, behind);
    crossing = two_sided >= 2 && Scalar(2 * two_sided) >= options.crossing_share * Scalar(own);
  }
  return {canonicalSign<Scalar>(direction), crossing};
}

/// Arc-length resampling of a polyline: evenly spaced points at about `spacing`, both ends kept.
template <typename Scalar>
std::vector<Vector3<Scalar>> resampleByArcLength(const std::vector<Vector3<Scalar>>& polyline,
                                                 Scalar spacing, std::int64_t max_points) {
  std::vector<Scalar> cumulative(polyline.size(), Scalar(0));
  for (std::size_t i = 1; i < polyline.size(); ++i) {
    cumulative[i] = cumulative[i - 1] + (polyline[i] - polyline[i - 1]).norm();
  }
  const Scalar total = polyline.empty() ? Scalar(0) : cumulative.back();
  if (!(total > Scalar(0)))
    return polyline.empty() ? polyline : std::vector<Vector3<Scalar>>{polyline.front()};
  const Scalar steps_real = std::max(Scalar(1), std::round(total / spacing));
  detail::require(steps_real < Scalar(max_points),
                  "spacing is too small: a centre line would exceed max_points points");
  const std::int64_t steps = static_cast<std::int64_t>(steps_real);
  std::vector<Vector3<Scalar>> resampled;
  resampled.reserve(static_cast<std::size_t>(steps + 1));
  std::size_t piece = 1;
  for (std::int64_t k = 0; k <= steps; ++k) {
    const Scalar s = k == steps ? total : total * Scalar(k) / Scalar(steps);
    while (piece + 1 < polyline.size() && cumulative[piece] < s) ++piece;
    const Scalar length = cumulative[piece] - cumulative[piece - 1];
    const Scalar t = length > Scalar(0) ? (s - cumulative[piece - 1]) / length : Scalar(1);
    resampled.push_back(polyline[piece - 1] + std::clamp(t, Scalar(0), Scalar(1)) *
                                                  (polyline[piece] - polyline[piece - 1]));
  }
  return resampled;
}

template <typename Scalar>
Scalar polylineLength(const std::vector<Vector3<Scalar>>& polyline) {
  Scalar total = 0;
  for (std::size_t i = 1; i < polyline.size(); ++i) total += (polyline[i] - polyline[i - 1]).norm();
  return total;
}

template <typename Scalar>
bool lexicographicallyLess(const Vector3<Scalar>& a, const Vector3<Scalar>& b) {
  return std::lexicographical_compare(a.data(), a.data() + 3, b.data(), b.data() + 3);
}

/// Compressed-row adjacency among tube points: neighbours of i are targets[offsets[i] ..
/// offsets[i + 1]), ascending.
struct Adjacency {
  std::vector<std::int64_t> offsets;
  std::vector<std::uint32_t> targets;
};

template <typename Scalar>
struct SegmentEnd {
  Vector3<Scalar> position;
  Vector3<Scalar> tangent;  // unit, pointing out of the segment
};

template <typename Scalar>
struct Segment {
  std::vector<std::int64_t> members;  // ascending
  std::vector<Vector3<Scalar>> centerline;
  SegmentEnd<Scalar> ends[2];  // [0] at centerline.front(), [1] at centerline.back()
};

/// Graph distances from `source` over the segment's edges (Euclidean edge lengths).
template <typename Scalar, typename Cloud>
void geodesicDistances(const Cloud& cloud, const Adjacency& adjacency, std::uint32_t source,
                       std::vector<Scalar>* distance, const std::vector<std::int64_t>& members) {
  for (std::int64_t m : members) (*distance)[m] = std::numeric_limits<Scalar>::infinity();
  using Entry = std::pair<Scalar, std::uint32_t>;  // ties resolve by index: deterministic
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> frontier;
  (*distance)[source] = 0;
  frontier.push({Scalar(0), source});
  while (!frontier.empty()) {
    const auto [d, i] = frontier.top();
    frontier.pop();
    if (d > (*distance)[i]) continue;
    for (std::int64_t e = adjacency.offsets[i]; e < adjacency.offsets[i + 1]; ++e) {
      const std::uint32_t j = adjacency.targets[e];
      const Scalar candidate = d + (cloud.row(j) - cloud.row(i)).norm();
      if (candidate < (*distance)[j]) {
        (*distance)[j] = candidate;
        frontier.push({candidate, j});
      }
    }
  }
}

/// Ordered centre line of a segment. Points are binned by their graph distance from one
/// extreme end (found by a double sweep): on a tube the level sets of that distance are slabs
/// across the tube, even along bends, so each bin's centroid is a centre-line point.
template <typename Scalar, typename Cloud>
std::vector<Vector3<Scalar>> segmentCenterline(const Cloud& cloud, const Adjacency& adjacency,
                                               const std::vector<std::int64_t>& members,
                                               const TracingOptions<Scalar>& options,
                                               std::vector<Scalar>* distance) {
  // Starting from the lexicographically lowest point makes the result independent of the
  // input order.
  std::int64_t start = members.front();
  for (std::int64_t m : members) {
    if (lexicographicallyLess<Scalar>(cloud.row(m).transpose(), cloud.row(start).transpose()))
      start = m;
  }
  const auto farthest = [&]() {
    std::int64_t best = members.front();
    for (std::int64_t m : members)
      if ((*distance)[m] > (*distance)[best]) best = m;
    return best;
  };
  geodesicDistances(cloud, adjacency, static_cast<std::uint32_t>(start), distance, members);
  const std::int64_t end = farthest();
  geodesicDistances(cloud, adjacency, static_cast<std::uint32_t>(end), distance, members);
  const Scalar longest = (*distance)[farthest()];
  const Scalar bins_real = std::floor(longest / options.spacing) + Scalar(1);
  detail::require(bins_real < Scalar(options.max_points),
                  "spacing is too small: a centre line would exceed max_points points");
  const std::size_t n_bins = static_cast<std::size_t>(bins_real);
  std::vector<Vector3<Scalar>> sums(n_bins, Vector3<Scalar>::Zero());
  std::vector<int> counts(n_bins, 0);
  for (std::int64_t m : members) {
    const std::size_t bin =
        std::min(n_bins - 1, static_cast<std::size_t>((*distance)[m] / options.spacing));
    sums[bin] += cloud.row(m).transpose();
    ++counts[bin];
  }
  std::vector<int> filled;
  for (int c : counts)
    if (c > 0) filled.push_back(c);
  std::nth_element(filled.begin(), filled.begin() + filled.size() / 2, filled.end());
  const int median = filled[filled.size() / 2];
  // End bins holding under half the median are partial slabs (the tube's cap), whose
  // centroids sit off the axis.
  std::size_t first = 0, last = n_bins;
  while (first < last && 2 * counts[first] < median) ++first;
  while (last > first && 2 * counts[last - 1] < median) --last;
  std::vector<Vector3<Scalar>> centroids;
  for (std::size_t b = first; b < last; ++b) {
    if (counts[b] > 0) centroids.push_back(sums[b] / Scalar(counts[b]));
  }
  return centroids;
}

/// Re-centres each centre-line point on the slab of its segment across the cable there: the
/// segment's points within spacing / 2 along the local tangent and core_radius beside it. The
/// bins' level sets lean where graph paths wind around the tube, which biases only the partial
/// bins at the ends; a slab is square to the cable everywhere.
template <typename Scalar, typename Cloud>
void recentreOnSlabs(const Cloud& cloud, const KDTree<Scalar>& tree,
                     const std::vector<int>& component, int id,
                     const TracingOptions<Scalar>& options, std::vector<Vector3<Scalar>>* line,
                     std::vector<std::uint32_t>* neighbours, std::vector<Scalar>* squared) {
  const std::size_t n = line->size();
  if (n < 2) return;
  const Scalar half = Scalar(0.5) * options.spacing;
  const Scalar reach = std::sqrt(half * half + options.core_radius * options.core_radius);
  std::vector<Vector3<Scalar>> refined(n);
  for (std::size_t k = 0; k < n; ++k) {
    const Vector3<Scalar>& vertex = (*line)[k];
    const Vector3<Scalar> tangent =
        ((*line)[std::min(k + 1, n - 1)] - (*line)[k > 0 ? k - 1 : 0]).normalized();
    tree.radius(vertex, reach, neighbours, squared);
    Vector3<Scalar> sum = Vector3<Scalar>::Zero();
    int count = 0;
    for (std::uint32_t j : *neighbours) {
      if (component[j] != id) continue;
      const Vector3<Scalar> offset = cloud.row(j).transpose() - vertex;
      const Scalar along = offset.dot(tangent);
      if (std::abs(along) > half) continue;
      if ((offset - along * tangent).squaredNorm() > options.core_radius * options.core_radius) {
        continue;
      }
      sum += cloud.row(j).transpose(), ++count;
    }
    refined[k] = count > 0 ? Vector3<Scalar>(sum / Scalar(count)) : vertex;
  }
  *line = std::move(refined);
}

/// Unit tangent pointing out of the centre line at its front (`at_front`) or back: the major
/// axis of the centre-line points within `window` of arc length from that end. (A quadratic
/// fit, which would follow a bend, proved too noisy over so few points.)
template <typename Scalar>
Vector3<Scalar> endTangent(const std::vector<Vector3<Scalar>>& line, bool at_front, Scalar window) {
  const std::size_t n = line.size();
  const auto at = [&](std::size_t k) -> const Vector3<Scalar>& {
    return at_front ? line[k] : line[n - 1 - k];
  };
  std::vector<Vector3<Scalar>> used{at(0)};
  Scalar walked = 0;
  for (std::size_t k = 1; k < n; ++k) {
    walked += (at(k) - at(k - 1)).norm();
    if (walked > window && used.size() >= 2) break;
    used.push_back(at(k));
  }
  Vector3<Scalar> mean = Vector3<Scalar>::Zero();
  for (const auto& point : used) mean += point;
  mean /= Scalar(used.size());
  Matrix3<Scalar> covariance = Matrix3<Scalar>::Zero();
  for (const auto& point : used) covariance += (point - mean) * (point - mean).transpose();
  Vector3<Scalar> tangent = principalAxes(covariance).major;
  if (tangent.dot(at(0) - mean) < Scalar(0)) tangent = -tangent;
  return tangent;
}

template <typename Scalar>
Scalar angleBetween(const Vector3<Scalar>& a, const Vector3<Scalar>& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

/// Cubic Hermite curve from end `from` to end `to` (their outward tangents scaled by the gap),
/// sampled at about `spacing`, ends excluded.
template <typename Scalar>
std::vector<Vector3<Scalar>> hermiteBridge(const SegmentEnd<Scalar>& from,
                                           const SegmentEnd<Scalar>& to, Scalar spacing) {
  const Vector3<Scalar> gap = to.position - from.position;
  const Scalar length = gap.norm();
  const int interior = static_cast<int>(std::floor(length / spacing));
  const Vector3<Scalar> m0 = length * from.tangent, m1 = -length * to.tangent;
  std::vector<Vector3<Scalar>> bridge;
  for (int k = 1; k <= interior; ++k) {
    const Scalar u = Scalar(k) / Scalar(interior + 1), u2 = u * u, u3 = u2 * u;
    bridge.push_back((2 * u3 - 3 * u2 + 1) * from.position + (u3 - 2 * u2 + u) * m0 +
                     (-2 * u3 + 3 * u2) * to.position + (u3 - u2) * m1);
  }
  return bridge;
}

struct Link {
  double cost;
  int a, b;  // end ids: 2 * segment + (0 front, 1 back)
  bool operator<(const Link& other) const {
    return std::tie(cost, a, b) < std::tie(other.cost, other.a, other.b);
  }
};

inline int findRoot(std::vector<int>* parent, int i) {
  while ((*parent)[i] != i) i = (*parent)[i] = (*parent)[(*parent)[i]];
  return i;
}

template <typename Scalar>
void validateTracing(const TracingOptions<Scalar>& o) {
  const auto finite = [](Scalar v) { return std::isfinite(v); };
  require(finite(o.radius) && o.radius > 0, "radius must be finite and positive");
  require(finite(o.ratio) && o.ratio > 1, "ratio must be finite and greater than 1");
  require(o.min_neighbours >= 3, "min_neighbours must be at least 3");
  require(finite(o.core_radius) && o.core_radius > 0 && o.core_radius < o.radius,
          "core_radius must be positive and smaller than radius");
  require(finite(o.cone_angle) && o.cone_angle > 0 && o.cone_angle < Scalar(kPi / 2),
          "cone_angle must be in (0, pi/2)");
  require(finite(o.crossing_cone_angle) && o.crossing_cone_angle > 0 &&
              o.crossing_cone_angle < Scalar(kPi / 2),
          "crossing_cone_angle must be in (0, pi/2)");
  require(finite(o.crossing_share) && o.crossing_share > 0, "crossing_share must be positive");
  require(finite(o.group_radius) && o.group_radius > 0, "group_radius must be positive");
  require(finite(o.direction_agreement) && o.direction_agreement >= 0 && o.direction_agreement <= 1,
          "direction_agreement must be in [0, 1]");
  require(o.min_segment_points >= 1, "min_segment_points must be at least 1");
  require(finite(o.max_gap) && o.max_gap >= 0, "max_gap must be finite and non-negative");
  require(finite(o.max_link_angle) && o.max_link_angle > 0 && o.max_link_angle <= Scalar(kPi),
          "max_link_angle must be in (0, pi]");
  require(finite(o.tangent_window) && o.tangent_window > 0, "tangent_window must be positive");
  require(finite(o.spacing) && o.spacing > 0, "spacing must be finite and positive");
  require(finite(o.min_cable_length) && o.min_cable_length >= 0,
          "min_cable_length must be finite and non-negative");
  require(o.max_points >= 1, "max_points must be at least 1");
}

}  // namespace detail

/// Traces cables in `points` (N, 3). Deterministic and single-threaded; the result does not
/// depend on the order of the points (up to floating-point ties). Cost: one radius search and
/// O(k) work per point, k the neighbours within `radius`.
template <typename Scalar>
TracingResult<Scalar> traceCables(const Eigen::Ref<const Points3<Scalar>>& input,
                                  const TracingOptions<Scalar>& options = {}) {
  detail::validateTracing(options);
  detail::requireNonEmpty(input, "points");
  detail::requireFinite(input, "points");
  detail::require(input.rows() <= options.max_points, "points has " + std::to_string(input.rows()) +
                                                          " rows, more than max_points (" +
                                                          std::to_string(options.max_points) + ")");
  // The tree views contiguous xyz triples; a strided view is copied once.
  Points3<Scalar> copy;
  const Scalar* data = input.data();
  if (input.outerStride() != 3) copy = input, data = copy.data();
  const Eigen::Map<const Points3<Scalar>> cloud(data, input.rows(), 3);
  const Eigen::Index n = cloud.rows();
  const KDTree<Scalar> tree(data, n);

  TracingResult<Scalar> result;
  result.eigenvalues.resize(n, 3);
  result.directions.resize(n, 3);
  result.linearity.assign(n, Scalar(0));
  result.kinds.assign(n, PointKind::kSparse);

  // (a) Local PCA per point; tube points also get a cone direction and the crossing test.
  std::vector<std::uint32_t> neighbours;
  std::vector<Scalar> squared;
  detail::Chords<Scalar> chords;
  std::vector<int> all, rest;
  for (Eigen::Index i = 0; i < n; ++i) {
    tree.radius(cloud.row(i).transpose(), options.radius, &neighbours, &squared);
    const auto axes = detail::principalAxes(detail::covarianceOf<Scalar>(cloud, neighbours));
    result.eigenvalues.row(i) = axes.eigenvalues.transpose();
    result.directions.row(i) = axes.major.transpose();
    result.linearity[i] = detail::linearityOf(axes.eigenvalues);
    if (static_cast<int>(neighbours.size()) < options.min_neighbours) continue;
    if (!(result.linearity[i] > options.ratio)) {
      result.kinds[i] = PointKind::kSpread;
      continue;
    }
    const auto [direction, crossing] =
        detail::tubeDirection(cloud, i, neighbours, axes.major, options, &chords, &all, &rest);
    result.directions.row(i) = direction.transpose();
    result.kinds[i] = crossing ? PointKind::kCrossing : PointKind::kTube;
  }

  // (b) Segments: connected components of tube points within group_radius whose directions
  // agree. The edge test is symmetric, so the components do not depend on the input order.
  const auto is_tube = [&](std::int64_t i) { return result.kinds[i] == PointKind::kTube; };
  detail::Adjacency adjacency;
  adjacency.offsets.assign(n + 1, 0);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (is_tube(i)) {
      tree.radius(cloud.row(i).transpose(), options.group_radius, &neighbours, &squared);
      std::sort(neighbours.begin(), neighbours.end());
      for (std::uint32_t j : neighbours) {
        if (j == i || !is_tube(j)) continue;
        const Scalar agreement = std::abs(result.directions.row(i).dot(result.directions.row(j)));
        if (agreement >= options.direction_agreement) adjacency.targets.push_back(j);
      }
    }
    adjacency.offsets[i + 1] = static_cast<std::int64_t>(adjacency.targets.size());
  }
  std::vector<int> component(n, -1);
  std::vector<std::vector<std::int64_t>> groups;
  for (Eigen::Index seed = 0; seed < n; ++seed) {
    if (!is_tube(seed) || component[seed] >= 0) continue;
    const int id = static_cast<int>(groups.size());
    std::vector<std::int64_t> members{seed};
    component[seed] = id;
    for (std::size_t head = 0; head < members.size(); ++head) {
      const std::int64_t i = members[head];
      for (std::int64_t e = adjacency.offsets[i]; e < adjacency.offsets[i + 1]; ++e) {
        const std::uint32_t j = adjacency.targets[e];
        if (component[j] < 0) component[j] = id, members.push_back(j);
      }
    }
    std::sort(members.begin(), members.end());
    groups.push_back(std::move(members));
  }

  // (c) Ordered centre line and end tangents per segment; tiny or pointlike ones are dropped.
  std::vector<detail::Segment<Scalar>> segments;
  std::vector<Scalar> distance(n, Scalar(0));
  for (std::size_t id = 0; id < groups.size(); ++id) {
    auto& members = groups[id];
    if (static_cast<int>(members.size()) < options.min_segment_points) continue;
    std::vector<Vector3<Scalar>> centroids =
        detail::segmentCenterline(cloud, adjacency, members, options, &distance);
    if (centroids.size() < 2) continue;
    detail::recentreOnSlabs(cloud, tree, component, static_cast<int>(id), options, &centroids,
                            &neighbours, &squared);
    detail::Segment<Scalar> segment;
    segment.centerline =
        detail::resampleByArcLength(centroids, options.spacing, options.max_points);
    if (segment.centerline.size() < 2) continue;
    for (int side = 0; side < 2; ++side) {
      segment.ends[side].position =
          side == 0 ? segment.centerline.front() : segment.centerline.back();
      segment.ends[side].tangent =
          detail::endTangent(segment.centerline, side == 0, options.tangent_window);
    }
    segment.members = std::move(members);
    segments.push_back(std::move(segment));
  }

  // (d) Links between segment ends, greedy by cost: each end used once, no cycles.
  const int n_ends = static_cast<int>(2 * segments.size());
  std::vector<int> partner(n_ends, -1);
  if (n_ends >= 2 && options.max_gap > Scalar(0)) {
    Points3<Scalar> end_positions(n_ends, 3);
    for (int e = 0; e < n_ends; ++e)
      end_positions.row(e) = segments[e / 2].ends[e % 2].position.transpose();
    const KDTree<Scalar> end_tree(end_positions);
    std::vector<detail::Link> links;
    for (int a = 0; a < n_ends; ++a) {
      const auto& from = segments[a / 2].ends[a % 2];
      end_tree.radius(from.position, options.max_gap, &neighbours, &squared);
      for (std::uint32_t b : neighbours) {
        if (static_cast<int>(b) <= a || static_cast<int>(b) / 2 == a / 2) continue;
        const auto& to = segments[b / 2].ends[b % 2];
        const Vector3<Scalar> gap = to.position - from.position;
        const Scalar length = gap.norm();
        Scalar misfit = detail::angleBetween<Scalar>(from.tangent, -to.tangent);
        // Below one spacing the bridge direction is noise; the tangents alone decide.
        if (length > options.spacing) {
          misfit = std::max({misfit, detail::angleBetween<Scalar>(from.tangent, gap),
                             detail::angleBetween<Scalar>(-to.tangent, gap)});
        }
        if (misfit > options.max_link_angle) continue;
        const double cost = double(length / options.max_gap + misfit / options.max_link_angle);
        links.push_back({cost, a, static_cast<int>(b)});
      }
    }
    std::sort(links.begin(), links.end());
    std::vector<int> parent(segments.size());
    std::iota(parent.begin(), parent.end(), 0);
    for (const auto& link : links) {
      if (partner[link.a] >= 0 || partner[link.b] >= 0) continue;
      const int root_a = detail::findRoot(&parent, link.a / 2);
      const int root_b = detail::findRoot(&parent, link.b / 2);
      if (root_a == root_b) continue;  // would close a cycle
      parent[root_a] = root_b;
      partner[link.a] = link.b, partner[link.b] = link.a;
    }
  }

  // (e) Chains of linked segments become cables: centre lines joined by Hermite bridges,
  // resampled, oriented canonically and fitted with one spline. Without cycles every chain
  // has a free end to start from.
  result.labels.assign(n, -1);
  std::vector<bool> visited(segments.size(), false);
  for (std::size_t first = 0; first < segments.size(); ++first) {
    if (visited[first]) continue;
    if (partner[2 * first] >= 0 && partner[2 * first + 1] >= 0) continue;  // chain interior
    std::vector<Vector3<Scalar>> line;
    std::vector<std::int64_t> indices;
    int count = 0;
    int current = static_cast<int>(first), entry = partner[2 * first] < 0 ? 0 : 1;
    while (true) {
      visited[current] = true;
      ++count;
      const auto& segment = segments[current];
      if (entry == 0) {
        line.insert(line.end(), segment.centerline.begin(), segment.centerline.end());
      } else {
        line.insert(line.end(), segment.centerline.rbegin(), segment.centerline.rend());
      }
      indices.insert(indices.end(), segment.members.begin(), segment.members.end());
      const int exit = 2 * current + (1 - entry);
      const int next = partner[exit];
      if (next < 0) break;
      const auto bridge = detail::hermiteBridge(segment.ends[exit % 2],
                                                segments[next / 2].ends[next % 2], options.spacing);
      line.insert(line.end(), bridge.begin(), bridge.end());
      current = next / 2, entry = next % 2;
    }
    if (detail::polylineLength(line) < options.min_cable_length) continue;
    std::vector<Vector3<Scalar>> resampled =
        detail::resampleByArcLength(line, options.spacing, options.max_points);
    if (resampled.size() < 4) continue;  // too short for a cubic fit
    if (detail::lexicographicallyLess(resampled.back(), resampled.front())) {
      std::reverse(resampled.begin(), resampled.end());
    }
    Points3<Scalar> centerline(static_cast<Eigen::Index>(resampled.size()), 3);
    for (std::size_t k = 0; k < resampled.size(); ++k) centerline.row(k) = resampled[k].transpose();
    std::sort(indices.begin(), indices.end());
    CubicSpline3<Scalar> spline = CubicSpline3<Scalar>::fit(centerline);
    result.cables.push_back({std::move(centerline), std::move(spline), std::move(indices), count});
  }

  // (f) Canonical cable order, labels and obstacles.
  std::sort(result.cables.begin(), result.cables.end(), [](const auto& a, const auto& b) {
    if (a.indices.size() != b.indices.size()) return a.indices.size() > b.indices.size();
    return detail::lexicographicallyLess<Scalar>(a.centerline.row(0).transpose(),
                                                 b.centerline.row(0).transpose());
  });
  for (std::size_t c = 0; c < result.cables.size(); ++c) {
    for (std::int64_t i : result.cables[c].indices) result.labels[i] = static_cast<int>(c);
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    if (result.labels[i] < 0) result.obstacle_indices.push_back(i);
  }
  return result;
}

}  // namespace tabgrasp

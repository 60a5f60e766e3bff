// Fuzzes CubicSpline3 (spline.hpp): fit over point sequences with duplicates, few points, odd
// n_control and smoothing, and the constructor over raw knots. Invariants: a spline that was
// made has clamped, non-decreasing knots over [0, 1] (fit) and finite control points;
// evaluation clamps its parameter to the knot domain, is finite, and rejects NaN with
// std::invalid_argument; project refuses exactly the coordinates beyond
// maxSquarableCoordinate and otherwise finds a finite distance no farther than the nearest of
// its starting samples (samplesForProjection, ends included); the fit's parameters run from 0 to 1,
// increasing.
#include <algorithm>

#include "fuzz_common.hpp"
#include "tabgrasp/spline.hpp"

using tabgrasp::CubicSpline3;
using tabgrasp::Points3;
using tabgrasp::Vector3;
namespace fz = tabgrasp::fuzz;

namespace {

void checkSpline(const CubicSpline3<double>& spline, double magnitude, FuzzedDataProvider& data) {
  const std::vector<double>& knots = spline.knots();
  const int n = spline.nControl();
  FUZZ_CHECK(n >= 4 && static_cast<int>(knots.size()) == n + 4, "knot count");
  FUZZ_CHECK(std::is_sorted(knots.begin(), knots.end()), "knots not sorted");
  FUZZ_CHECK(spline.controlPoints().allFinite(), "control points not finite");
  const double low = knots.front(), high = knots.back();
  FUZZ_CHECK(low < high, "empty domain");
  // Finite arithmetic throughout while control points and knots stay moderate.
  const bool moderate = spline.controlPoints().cwiseAbs().maxCoeff() < 1e100 && magnitude < 1e100;
  const double ts[] = {low, high, 0.5 * (low + high),
                       data.ConsumeFloatingPointInRange<double>(low, high),
                       fz::pickScalar(data, 10.0)};
  for (double t : ts) {
    std::pair<Vector3<double>, Vector3<double>> pt;
    if (!fz::acceptsInput([&] { pt = spline.pointAndTangent(t); })) {
      FUZZ_CHECK(!std::isfinite(t), "finite parameter %g refused", t);
      continue;
    }
    FUZZ_CHECK(std::isfinite(t), "non-finite parameter accepted");
    FUZZ_CHECK(pt.first.allFinite(), "evaluate(%g) is not finite", t);
    if (moderate) FUZZ_CHECK(pt.second.allFinite(), "tangent(%g) is not finite", t);
    if (t < low) FUZZ_CHECK(pt.first == spline.evaluate(low), "evaluate below the domain");
    if (t > high) FUZZ_CHECK(pt.first == spline.evaluate(high), "evaluate above the domain");
  }
  if (!moderate) return;
  const double length = spline.length();
  FUZZ_CHECK(std::isfinite(length) && length >= 0, "length %g", length);
  const double chord = (spline.evaluate(high) - spline.evaluate(low)).norm();
  // Gauss-Legendre (4 nodes a span) may fall short of a sharp bend: 2 % slack.
  FUZZ_CHECK(length >= 0.98 * chord - 1e-12, "length %g below the chord %g", length, chord);
  if (low == 0 && high == 1) {
    const Points3<double> samples = spline.sample(data.ConsumeIntegralInRange<int>(2, 50));
    FUZZ_CHECK(samples.allFinite(), "samples not finite");
    const Vector3<double> query = fz::pickVector(data, 2.0 * (magnitude + 1));
    tabgrasp::CurveProjection<double> projection;
    // project refuses coordinates whose squared distances may overflow, and only those.
    const double bound = tabgrasp::detail::maxSquarableCoordinate<double>();
    const bool in_domain = query.allFinite() && query.cwiseAbs().maxCoeff() <= bound &&
                           spline.controlPoints().cwiseAbs().maxCoeff() <= bound;
    const bool accepted = fz::acceptsInput([&] { projection = spline.project(query); });
    FUZZ_CHECK(accepted == in_domain, "project: accepted %d, query and curve in its domain %d",
               int(accepted), int(in_domain));
    if (!accepted) return;
    FUZZ_CHECK(std::isfinite(projection.distance) && projection.distance >= 0, "distance");
    FUZZ_CHECK(projection.parameter >= 0 && projection.parameter <= 1, "parameter %g",
               projection.parameter);
    // project's documented bound: no farther than the nearest of its own starting samples.
    const Points3<double> grid = spline.sample(spline.samplesForProjection());
    const double nearest_sample = (grid.rowwise() - query.transpose()).rowwise().norm().minCoeff();
    FUZZ_CHECK(projection.distance <= nearest_sample * (1 + 1e-9) + 1e-12,
               "project: %g, a sample is %g away", projection.distance, nearest_sample);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* bytes, std::size_t size) {
  FuzzedDataProvider data(bytes, size);
  if (data.ConsumeIntegral<std::uint8_t>() < 32) {  // the constructor over raw knots
    const int n = data.ConsumeIntegralInRange<int>(0, 12);
    std::vector<double> knots(data.ConsumeIntegralInRange<int>(0, 20));
    for (double& knot : knots) knot = data.ConsumeBool() ? 0.0 : fz::pickScalar(data, 2.0);
    if (data.ConsumeBool()) std::sort(knots.begin(), knots.end());
    Points3<double> control = fz::pickPoints(data, n, 1.0);
    std::unique_ptr<CubicSpline3<double>> spline;
    if (!fz::acceptsInput(
            [&] { spline = std::make_unique<CubicSpline3<double>>(knots, control); })) {
      return 0;
    }
    checkSpline(*spline, fz::largestMagnitude(control), data);
    return 0;
  }
  const double scale = fz::pickPositive(data, 1.0);
  const Points3<double> points = fz::pickPoints(data, 80, std::isfinite(scale) ? scale : 1.0);
  tabgrasp::SplineFitOptions<double> options;
  options.n_control = data.ConsumeIntegralInRange<int>(-1, static_cast<int>(points.rows()) + 2);
  if (data.ConsumeBool()) options.smoothing = fz::pickScalar(data, 10.0);
  std::vector<double> parameters;
  std::unique_ptr<CubicSpline3<double>> spline;
  if (!fz::acceptsInput([&] {
        spline = std::make_unique<CubicSpline3<double>>(
            CubicSpline3<double>::fit(points, options, &parameters));
      })) {
    return 0;
  }
  FUZZ_CHECK(static_cast<Eigen::Index>(parameters.size()) == points.rows(), "parameters size");
  FUZZ_CHECK(parameters.front() == 0 && parameters.back() == 1, "parameters span [%g, %g]",
             parameters.front(), parameters.back());
  for (std::size_t i = 1; i < parameters.size(); ++i) {
    FUZZ_CHECK(parameters[i] > parameters[i - 1], "parameters not increasing at %zu", i);
  }
  FUZZ_CHECK(spline->knots().front() == 0 && spline->knots().back() == 1, "fit domain");
  checkSpline(*spline, fz::largestMagnitude(points), data);
  return 0;
}

// Fails to compile unless the nanoflann header in use is at least TABGRASP_EXPECT_NANOFLANN_MIN,
// and checks at run time that kdtree.hpp's compatibility shim took the matching branch.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cstdio>
#include <type_traits>

#include "tabgrasp/kdtree.hpp"

static_assert(NANOFLANN_VERSION >= TABGRASP_EXPECT_NANOFLANN_MIN,
              "the nanoflann header in use is older than the one this check asks for");

TEST(DependencyFallback, NanoflannShimBranch) {
  std::printf("nanoflann 0x%x, Eigen %d.%d.%d\n", NANOFLANN_VERSION, EIGEN_WORLD_VERSION,
              EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION);
#if NANOFLANN_VERSION >= 0x150
  EXPECT_TRUE((std::is_same<tabgrasp::nanoflann_compat::SearchParameters,
                            nanoflann::SearchParameters>::value));
  EXPECT_TRUE((std::is_same<tabgrasp::nanoflann_compat::RadiusMatch<std::uint32_t, float>,
                            nanoflann::ResultItem<std::uint32_t, float>>::value));
#else
  EXPECT_TRUE((std::is_same<tabgrasp::nanoflann_compat::SearchParameters,
                            nanoflann::SearchParams>::value));
#endif
}

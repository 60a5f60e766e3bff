// Everything tabgrasp offers to C++ code, in one include.
#pragma once

#include "tabgrasp/box_counter.hpp"
#include "tabgrasp/camera.hpp"
#include "tabgrasp/kdtree.hpp"
#include "tabgrasp/planner.hpp"
#include "tabgrasp/raycast.hpp"
#include "tabgrasp/recipe.hpp"
#include "tabgrasp/spline.hpp"
#include "tabgrasp/tracing.hpp"
#include "tabgrasp/triangulation.hpp"
#include "tabgrasp/types.hpp"

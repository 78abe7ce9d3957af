// The precompiled headers of every ups target (cmake/pch.cmake): system headers only.
// Marked as a system header so that what GCC reports from inside them stays suppressed
// when they come from the precompiled file, as it is when they are included directly.
#pragma once
#pragma GCC system_header

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <deque>
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <thread>
#include <unordered_map>
#include <utility>
#include <vector>

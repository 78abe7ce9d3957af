// Precompiled for targets that link GoogleTest (cmake/pch.cmake).
#pragma once
#pragma GCC system_header

#include "lib.hpp"

#include <gtest/gtest.h>

// Precompiled for targets that link CLI11 (cmake/pch.cmake).
#pragma once
#pragma GCC system_header

#include "lib.hpp"

#include <CLI/CLI.hpp>

// Internal: the model factories the description loader dispatches to, by [kinematics].type.
#pragma once

#include <toml++/toml.h>

#include <memory>
#include <string>

#include "ups/kinematics.hpp"

namespace ups::kin::detail {

/// Reads typed fields of a TOML table, throwing DescriptionError "FILE: KEY: expected ...".
class Fields {
 public:
  Fields(const toml::table& t, std::string file, std::string prefix)
      : t_(t), file_(std::move(file)), prefix_(std::move(prefix)) {}
  double number(const char* key) const;
  double number_or(const char* key, double fallback) const;
  std::string string(const char* key) const;
  std::string string_or(const char* key, std::string fallback) const;
  Eigen::Vector3d vec3(const char* key) const;
  Eigen::Vector3d vec3_or(const char* key, const Eigen::Vector3d& fallback) const;
  const toml::table& table(const char* key) const;
  const toml::array& array(const char* key) const;
  bool has(const char* key) const { return t_.contains(key); }
  /// Every key of the table must be one of `known`: a misspelt key is an error, not a
  /// silently ignored setting.
  void only(std::initializer_list<const char*> known) const;
  [[noreturn]] void fail(const std::string& key, const std::string& expected,
                         const std::string& found) const;
  std::string path(const std::string& key) const { return prefix_.empty() ? key : prefix_ + "." + key; }
  const std::string& file() const { return file_; }
  const toml::table& raw() const { return t_; }

 private:
  const toml::table& t_;
  std::string file_, prefix_;
};

std::string describe(const toml::node* n);   // "a string", "nothing", ...

/// Parses TOML text, throwing DescriptionError "FILE:LINE:COL: message".
toml::table parse_toml(std::string_view text, const std::string& source);
/// Builds a robot from a parsed description (what parse_robot does after parsing). `like`:
/// a robot built before from a similar description, whose immutable tables the new one may
/// share where they would come out the same (calibration rebuilds the robot per evaluation).
std::unique_ptr<Robot> build_robot(const toml::table& root, const std::string& source, const Robot* like = nullptr);

/// The UPSarm of the paper ([kinematics] type = "upsarm").
std::unique_ptr<Robot> make_upsarm(RobotInfo info, const Fields& kin, const Robot* like = nullptr);
/// A generic serial robot in modified D-H ([kinematics] type = "dh").
std::unique_ptr<Robot> make_dh_robot(RobotInfo info, const Fields& kin);

}  // namespace ups::kin::detail

// Robots, drivers and emulated inputs as upsrun's options name them.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "ups/session.hpp"

namespace ups::session {

std::unique_ptr<kin::Robot> load_robot(const std::string& path) {
  try {
    if (path.empty()) return kin::default_robot();
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec))
      throw Failure(Exit::Io, path + ": cannot open the robot description" +
                                  (std::filesystem::exists(path, ec) ? " (not a file)" : " (no such file)"));
    std::ifstream in(path, std::ios::binary);
    std::ostringstream text;
    text << in.rdbuf();
    if (!in && !in.eof()) throw Failure(Exit::Io, path + ": cannot read the robot description");
    return kin::parse_robot(text.str(), path);
  } catch (const kin::DescriptionError& e) {
    throw Failure(Exit::Data, e.what());
  }
}

InputEvent parse_input_event(const std::string& spec) {
  auto bad = [&] { return Failure(Exit::Usage, "--input " + spec + ": expected N=on@SECONDS or N=off@SECONDS (N from 1, SECONDS from 0)"); };
  const auto eq = spec.find('='), at = spec.find('@');
  if (eq == std::string::npos || at == std::string::npos || at < eq) throw bad();
  InputEvent ev;
  try {
    std::size_t used = 0;
    ev.n = std::stoi(spec.substr(0, eq), &used);
    if (used != eq || ev.n < 1) throw bad();   // I/O numbers start at 1
    const std::string state = spec.substr(eq + 1, at - eq - 1);
    if (state != "on" && state != "off") throw bad();
    ev.on = state == "on";
    const std::string t = spec.substr(at + 1);
    ev.t = std::stod(t, &used);
    // A time must be a number a run can reach: not inf, not nan, not beyond 10⁹ s.
    if (used != t.size() || !std::isfinite(ev.t) || ev.t < 0 || ev.t > 1e9) throw bad();
  } catch (const std::logic_error&) {   // stoi/stod: not a number, or out of range
    throw bad();
  }
  return ev;
}

namespace {
void configure(rt::EmulatedIo& io, const std::vector<InputEvent>& inputs, bool loopback) {
  for (const auto& e : inputs) {
    if (io.count() > 0 && e.n > io.count())
      throw Failure(Exit::Usage, "--input " + std::to_string(e.n) + ": the driver's inputs are 1 to " + std::to_string(io.count()));
    io.schedule_input(e.n, e.on, e.t);
  }
  io.set_loopback(loopback);
}
}  // namespace

Drivers make_drivers(const std::string& spec, const kin::Robot& robot, const std::vector<InputEvent>& inputs,
                     bool loopback, const DriverOptions& options) {
  Drivers d;
  if (!(options.package_lb >= 0 && options.package_lb <= 1e4))
    throw Failure(Exit::Usage, "--package: expected a mass in [0, 10000] lb");
  if (options.package_lb > 0 && spec != "emulator")
    throw Failure(Exit::Usage,
                  "--package is what the emulated plant carries: it needs --driver emulator (a board's plant carries "
                  "upsboard --package)");
  try {
    d.feedforward = std::make_shared<const rt::Feedforward>(robot, options.feedforward);
  } catch (const std::exception& e) {
    throw Failure(Exit::Data, e.what());
  }
  if (spec.rfind("net:", 0) == 0) {
    const std::string where = spec.substr(4);
    const auto colon = where.rfind(':');
    int port = -1;
    try {
      if (colon != std::string::npos) port = std::stoi(where.substr(colon + 1));
    } catch (const std::logic_error&) {
    }
    if (colon == std::string::npos || port <= 0 || port > 65535)
      throw Failure(Exit::Usage, "--driver " + spec + ": expected net:HOST:PORT");
    if (!inputs.empty() || loopback)
      throw Failure(Exit::Usage, "--input and --loopback emulate inputs; a board has its own (--driver " + spec + ")");
    try {
      // The board runs the robot's own plant and checks the feedforward against the same
      // model (ServoBoard from a kin::Robot, upsboard --robot): it is sent the trajectory
      // task's feedforward (rt::Feedforward, as the emulator is), scaled to the drives' DAC.
      const auto model = rt::default_dynamics(robot);
      d.dynamics = model;
      d.driver = std::make_unique<rt::NetDriver>(robot.info(), model, where.substr(0, colon), port, 200,
                                                 options.time_scale);
      d.driver->start(robot.home());   // is the board there? An I/O error before anything runs.
    } catch (const rt::DriverError& e) {
      throw Failure(Exit::Io, e.what());
    }
    d.external_inputs = true;
    return d;
  }
  if (spec == "ideal") {
    d.feedforward.reset();
    auto ideal = std::make_unique<rt::IdealDriver>(robot.num_actuators());
    configure(ideal->io(), inputs, loopback);
    d.driver = std::move(ideal);
    return d;
  }
  if (spec == "emulator") {
    rt::ServoOptions so;
    so.package_lb = options.package_lb;
    std::unique_ptr<rt::ServoEmulator> servo;
    try {
      servo = std::make_unique<rt::ServoEmulator>(robot, so);
    } catch (const std::exception& e) {
      throw Failure(Exit::Data, e.what());
    }
    configure(servo->io(), inputs, loopback);
    d.dynamics = servo->model();
    d.emulator = servo.get();
    d.driver = std::move(servo);
    return d;
  }
  throw Failure(Exit::Usage, "--driver " + spec + ": expected emulator, ideal or net:HOST:PORT");
}

}  // namespace ups::session

// Runs the paper's Listing 1 on the ideal driver through the installed libraries.
#include <iostream>
#include <sstream>

#include "ups/session.hpp"

int main() {
  using namespace ups;
  auto robot = kin::default_robot();
  const char* listing1 =
      "acceleration 0.5\nmove @3 50.75\nspeed 0.15\nacceleration 0.2\ndisable sinusoidalaccel\n"
      "disable sinusoidaldecel\nmove #3 90\n";
  auto compiled = lang::compile_source(listing1, "listing1", *robot);
  if (!compiled.program) return 1;
  session::Drivers d = session::make_drivers("ideal", *robot, {}, false);
  std::ostringstream prints;
  session::Session s(*robot, d, {}, prints);
  const session::Outcome out = s.run(*compiled.program);
  if (out.exit != session::Exit::Ok) return 2;
  std::cout << robot->info().name << ": listing 1 plans " << s.controller().report().back().end_tick << " ticks\n";
  return 0;
}

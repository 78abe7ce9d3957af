// Busy processes for the determinism tests: forks children that spin on the CPU for as long
// as the guard lives, so a test can run its calls on a loaded machine. The children are
// killed (SIGKILL) and reaped when the guard goes out of scope; each also dies with its
// parent (PR_SET_PDEATHSIG) and after a minute at most (alarm), so a crashed test leaves
// nothing spinning. The tests compare results only: nothing depends on how slow the load
// makes them.
#pragma once

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <vector>

namespace kt {

class BusyProcesses {
 public:
  explicit BusyProcesses(int n) {
    const pid_t parent = getpid();
    for (int i = 0; i < n; ++i) {
      pid_t pid = fork();
      if (pid == 0) {
        prctl(PR_SET_PDEATHSIG, SIGKILL);
        if (getppid() != parent) _exit(0);
        alarm(60);
        volatile unsigned long spin = 0;
        for (;;) spin = spin + 1;
      }
      if (pid > 0) children_.push_back(pid);
    }
  }
  ~BusyProcesses() {
    for (pid_t pid : children_) kill(pid, SIGKILL);
    for (pid_t pid : children_) waitpid(pid, nullptr, 0);
  }
  BusyProcesses(const BusyProcesses&) = delete;
  BusyProcesses& operator=(const BusyProcesses&) = delete;
  int started() const { return static_cast<int>(children_.size()); }

 private:
  std::vector<pid_t> children_;
};

}  // namespace kt

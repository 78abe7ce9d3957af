// ups/drivers.hpp — the boundary to the hardware: what the trajectory task sends every cycle
// (Command), the two driver interfaces (MotionDriver: set points out, encoder positions back;
// IoPort: digital I/O), and the drivers behind them — the ideal driver, the cycle-accurate
// servo emulator, the UDP board driver and the emulated board on the other side of the wire.
// A library of its own (ups_drivers, on kinematics alone), so that the emulated board
// (upsboard) links nothing of the planner or the controller.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "ups/kinematics.hpp"

namespace ups::rt {

using kin::Vec;

/// An error of a driver's set-up, not of the arm: an address that is not one, a socket that
/// cannot be opened, an I/O number beyond what the driver carries. Its text lives in the
/// object (up to kCapacity − 1 chars; longer is cut, marked "..."), so that making, copying
/// and keeping one — a DriverFault on the clock thread — never allocates.
class DriverError : public std::exception {
 public:
  static constexpr std::size_t kCapacity = 512;
  explicit DriverError(std::string_view msg) noexcept;
  explicit DriverError(const char* msg) noexcept : DriverError(std::string_view(msg)) {}
  const char* what() const noexcept override { return text_; }

 private:
  char text_[kCapacity];
};

/// A message written into a fixed buffer of DriverError's capacity, for the fault paths of the
/// clock thread (no allocation): `FaultText t; t << "at tick " << tick << ...`. Past the
/// capacity the text is cut and ends in "...".
class FaultText {
 public:
  FaultText& operator<<(std::string_view s) noexcept;
  FaultText& operator<<(const char* s) noexcept { return *this << std::string_view(s); }
  FaultText& operator<<(char c) noexcept { return *this << std::string_view(&c, 1); }
  FaultText& operator<<(long long v) noexcept;
  FaultText& operator<<(unsigned long long v) noexcept;
  FaultText& operator<<(long v) noexcept { return *this << static_cast<long long>(v); }
  FaultText& operator<<(int v) noexcept { return *this << static_cast<long long>(v); }
  FaultText& operator<<(unsigned long v) noexcept { return *this << static_cast<unsigned long long>(v); }
  FaultText& operator<<(unsigned v) noexcept { return *this << static_cast<unsigned long long>(v); }
  /// printf-style, appended.
  FaultText& format(const char* fmt, ...) noexcept __attribute__((format(printf, 2, 3)));
  std::string_view view() const noexcept { return {buf_, len_}; }
  operator std::string_view() const noexcept { return view(); }
  bool empty() const noexcept { return len_ == 0; }
  void clear() noexcept {
    len_ = 0;
    buf_[0] = '\0';
  }

 private:
  char buf_[DriverError::kCapacity] = {};
  std::size_t len_ = 0;
};

/// What goes to a driver at each trajectory tick.
struct Command {
  long tick = 0;
  Vec q, qd, qdd;     // actuator set point (internal units)
  Vec feedforward;    // feedforward force/torque per actuator (zero where none is modelled)
  int segment = 0;    // the segment it belongs to (1-based, in program order; 0: at rest)
  bool blending = false;   // in the transition out of that segment
  /// The carriage (Eq. 23's b_z, `carriage Z`): its set point (in, in/s, in/s²) and its
  /// feedforward (lbf), in every command of a robot with a [carriage] (it stands still while
  /// the arm moves). A driver that carries its axis (MotionDriver::carries_carriage) follows
  /// it; the others are never sent a command that moves it.
  double carriage = 0, carriage_v = 0, carriage_a = 0;
  double carriage_ff = 0;
  /// Where the driver's encoder read the carriage at the end of the command's cycle (in): set
  /// by the controller in what it hands to Controller::on_tick (the set point itself when the
  /// driver does not carry the carriage, which then never moves); a driver ignores it.
  double carriage_measured = 0;
};

/// A fault of a driver or of what it reported, typed so that the controller can tell what it
/// may still do. A following error or an implausible reading leaves the link and the servos
/// working, so a controlled stop is still possible; after a lost link, a tripped board, a
/// refused session or a protocol mismatch nothing more can be commanded. Every message names
/// the axis (where there is one), its values in encoder counts and in the axis's unit, and the
/// trajectory tick.
class DriverFault : public DriverError {
 public:
  enum class Kind {
    LinkLost,         // no answer to a request, after the retries
    BoardTripped,     // the board (or the in-process servo emulator) reports a trip
    Implausible,      // an answer no axis can produce: an overflow value, beyond travel, a jump
    FollowingError,   // the measured position too far from the commanded one
    Refused,          // the board is in another controller's session
    Protocol,         // another protocol version, axis count or period, a request the board cannot follow
    SetPointRefused,  // the board refused a set point (its limits, its pacing) and brings the axes to rest itself
    LostLinkStop,     // the board's watchdog found the link lost and brought the axes to rest itself
    Pacing,           // the driver would have sent set points faster than the trajectory period
  };
  DriverFault(Kind kind, long tick, int axis, std::string_view msg) noexcept
      : DriverError(msg), kind(kind), tick(tick), axis(axis) {}
  Kind kind;
  long tick;   // trajectory tick (−1: at the start, before the first)
  int axis;    // actuator index from 0; −1 when the fault is not one axis's
  /// The link and the servos still work: the controller may still command a stop.
  bool controlled_stop_possible() const { return kind == Kind::FollowingError || kind == Kind::Implausible; }
  /// The board itself brings (or has brought) the axes to rest within their deceleration
  /// limits: the controller sends nothing more, and the stop is still a controlled one.
  bool board_stops() const { return kind == Kind::SetPointRefused || kind == Kind::LostLinkStop; }
};
/// "link lost", "board tripped", "implausible answer", "following error", "refused", "protocol",
/// "set point refused", "stopped on a lost link", "pacing".
std::string_view fault_kind_name(DriverFault::Kind k);

/// The following-error check the controller makes at every trajectory tick, whatever the
/// driver. Law: for each actuator i, with q_i(k) the set point of tick k and m_i(k) the
/// position the driver measured at the end of that tick's cycle,
///
///     e_i(k) = |q_i(k) − m_i(k)|         fault when e_i(k) > E_i, or m_i(k) is not finite,
///
/// where E_i is the actuator's `following_error` (robot description, internal units; default
/// 1000 encoder counts). The first axis beyond its limit is reported, as a
/// DriverFault::Kind::FollowingError.
class FollowingErrorMonitor {
 public:
  explicit FollowingErrorMonitor(const kin::RobotInfo& info) : axes_(info.actuators) {}
  /// The fault of the first axis beyond its limit, or nothing.
  std::optional<DriverFault> check(const Command& c, const Vec& measured) const;

 private:
  std::vector<kin::ActuatorSpec> axes_;
};

/// The plausibility of the encoder counts a board answers; NetDriver checks every answer
/// before it believes it. Law, for each axis i with c_i encoder counts per internal unit,
/// travel [min_i, max_i], following-error limit E_i, speed limit vmax_i and trajectory
/// cycle T_t:
///
///     |m_i| < 2^31 − 2^16                              not an overflow or sentinel value
///     (min_i − E_i)·c_i ≤ m_i ≤ (max_i + E_i)·c_i      within the travel (the set points are,
///                                                      and the arm lags them by E_i at most)
///     |m_i(k) − m_i(k−1)| ≤ 1.25·vmax_i·T_t·c_i + 2    a move the axis can make in one cycle
///                                                      (25 % over vmax; 2 counts of encoder
///                                                      quantisation)
///
/// The last compares consecutive answers, one trajectory cycle apart; reset() forgets the
/// previous one (a start re-seats the servos). A frozen encoder passes these checks and is
/// caught by the FollowingErrorMonitor as soon as the command has moved away by E_i.
class PlausibilityCheck {
 public:
  explicit PlausibilityCheck(const kin::RobotInfo& info);
  void reset() { have_previous_ = have_previous_carriage_ = false; }
  /// `counts`: one reading per axis. On success it becomes the previous reading.
  std::optional<DriverFault> check(long tick, const std::vector<std::int32_t>& counts);
  /// The same law for the carriage's counts ([carriage] travel, following_error, vmax and
  /// counts_per_unit), against its previous reading (reset() forgets it too); a robot without
  /// a carriage has none to check (nothing). Its fault's axis is the actuators' count.
  std::optional<DriverFault> check_carriage(long tick, std::int32_t counts);
  static constexpr std::int32_t kSentinel = 2147483647 - 65535;   // |m| at or beyond: overflow
  static constexpr double kSpeedMargin = 1.25;
  static constexpr double kQuantisationCounts = 2;

 private:
  std::vector<kin::ActuatorSpec> axes_;
  double cycle_;
  std::vector<std::int32_t> previous_;
  bool have_previous_ = false;
  std::optional<kin::CarriageSpec> carriage_;
  std::int32_t previous_carriage_ = 0;
  bool have_previous_carriage_ = false;
};

/// Encoder counts per internal unit of an actuator (the file gives counts per inch or per
/// degree; inside, rotary axes are in radians).
double counts_per_internal(const kin::ActuatorSpec& a);
/// "12345 counts (6.1725 in)": a value of the axis (internal units) as counts and in its unit.
std::string describe_counts(const kin::ActuatorSpec& a, double internal);
/// The same, appended to a FaultText (no allocation).
FaultText& describe_counts(FaultText& t, const kin::ActuatorSpec& a, double internal);
/// "at tick N", or "at the start" for a tick below 0.
FaultText& at_tick(FaultText& t, long tick);


/// The motion half of the boundary to the hardware: set points out, encoder positions back
/// (the servo boards, or their emulation). Faults are thrown as DriverFault by start/send or
/// reported by fault().
class MotionDriver {
 public:
  virtual ~MotionDriver() = default;
  virtual std::string name() const = 0;
  /// The arm stands at q; nothing has been commanded yet.
  virtual void start(const Vec& q) = 0;
  /// A new set point, at the start of a trajectory cycle.
  virtual void send(const Command& c) = 0;
  /// One real-time clock period (T_c) passes.
  virtual void clock(double dt_seconds) = 0;
  /// Actuator positions as the encoders read them now (a reference to the driver's own
  /// storage, valid until its next call: reading it allocates nothing).
  virtual const Vec& measured() const = 0;
  /// The driver's own fault (the servos tripped), once it has one; the controller then sends
  /// nothing more.
  virtual std::optional<DriverFault> fault() const { return std::nullopt; }
  /// Virtual time: true when the last trajectory cycle ran on the same set point as the one
  /// before and left the driver's whole state exactly as it found it, so further cycles on
  /// that set point change nothing and the controller may let idle time pass in one step.
  virtual bool settled() const { return false; }
  /// Virtual time: `cycles` trajectory cycles pass on the current set point of a settled
  /// driver (counters only; the state does not change).
  virtual void skip(long cycles) { (void)cycles; }
  /// The carriage's axis (Command::carriage, Eq. 23's b_z): whether this driver carries it.
  /// The controller runs no carriage move on a driver that does not (an error at the
  /// command's line, before anything moves).
  virtual bool carries_carriage() const { return false; }
  /// The carriage stands at c (inches); called before start().
  virtual void start_carriage(double c) { (void)c; }
  /// The carriage's position as its encoder reads it now (inches; carries_carriage() only).
  virtual double measured_carriage() const { return 0; }
};

/// The digital-I/O half. Inputs and outputs are numbered from 1, as in the language.
class IoPort {
 public:
  virtual ~IoPort() = default;
  /// The highest input/output number the port carries (the board protocol: 32); 0: no bound.
  virtual int count() const = 0;
  virtual void set_output(int n, bool on) = 0;
  virtual bool output(int n) const = 0;
  virtual bool input(int n) const = 0;
  /// Time passes (every clock period; in virtual time also idle time in one step): emulated
  /// inputs follow their schedule.
  virtual void advance(double seconds) { (void)seconds; }
  /// When the next scheduled input change is due (seconds from the start); nullopt: none is.
  virtual std::optional<double> next_event() const { return std::nullopt; }
  /// The inputs come from the outside world (a board): any may change at any time.
  virtual bool external() const { return false; }
};

/// Emulated digital I/O: inputs follow a schedule (input n becomes `on` at time t) and, with
/// a loopback plug, the outputs of the same number.
class EmulatedIo : public IoPort {
 public:
  int count() const override { return count_; }
  void set_output(int n, bool on) override;
  bool output(int n) const override;
  bool input(int n) const override;
  void advance(double seconds) override;
  std::optional<double> next_event() const override;
  /// Input n changes to `on` at time t (seconds from start).
  void schedule_input(int n, bool on, double t) { schedule_.push_back({t, n, on}); }
  /// Output n drives input n (a loopback plug).
  void set_loopback(bool on) { loopback_ = on; }
  /// The highest I/O number (default 32, as the board protocol carries).
  void set_count(int n) { count_ = n; }
  /// Every output off (with the loopback plug, their inputs too).
  void outputs_off() {
    for (auto& [n, on] : outputs_) {
      on = false;
      if (loopback_) inputs_[n] = false;
    }
  }

 private:
  struct Event { double t; int n; bool on; };
  double now_ = 0;
  bool loopback_ = false;
  int count_ = 32;
  std::map<int, bool> outputs_, inputs_;
  std::vector<Event> schedule_;
};

/// A driver with both halves: what a servo board (or its emulation) is.
class Driver : public MotionDriver, public IoPort {};

/// Follows every set point exactly: measured = commanded; emulated I/O.
class IdealDriver : public Driver {
 public:
  explicit IdealDriver(int num_actuators) : q_(Vec::Zero(num_actuators)) {}
  std::string name() const override { return "ideal"; }
  void start(const Vec& q) override { q_ = q; }
  void send(const Command& c) override {
    same_ = c.q == q_ && c.carriage == c_;
    q_ = c.q;
    c_ = c.carriage;
  }
  void clock(double) override {}
  const Vec& measured() const override { return q_; }
  bool settled() const override { return same_; }
  bool carries_carriage() const override { return true; }
  void start_carriage(double c) override { c_ = c; }
  double measured_carriage() const override { return c_; }
  int count() const override { return io_.count(); }
  void set_output(int n, bool on) override { io_.set_output(n, on); }
  bool output(int n) const override { return io_.output(n); }
  bool input(int n) const override { return io_.input(n); }
  void advance(double seconds) override { io_.advance(seconds); }
  std::optional<double> next_event() const override { return io_.next_event(); }
  void schedule_input(int n, bool on, double t) { io_.schedule_input(n, on, t); }
  void set_loopback(bool on) { io_.set_loopback(on); }
  EmulatedIo& io() { return io_; }

 private:
  Vec q_;
  double c_ = 0;
  bool same_ = false;
  EmulatedIo io_;
};

/// One actuator's decoupled model, the fallback for a robot description without [dynamics]:
/// inertia, a constant gravity load, Coulomb friction C·atan(q̇)·2/π (Cheng Eq. 47), viscous
/// friction (plant only) and the force at the DAC's full scale. With [dynamics] the same
/// fields carry the drive's numbers (inertia: the actuator-space principal inertia at home,
/// gravity: its gravity load there) for the DAC scaling and the gains; the feedforward and the
/// emulated plant then use the configuration-dependent model (rt::Feedforward).
struct AxisDynamics {
  double inertia = 1.0;    // reflected to the actuator (per in/s² or per rad/s²)
  double gravity = 0.0;    // constant load the actuator holds
  double coulomb = 0.0;    // C of C·atan(q̇)·2/π
  double viscous = 0.0;    // V of V·q̇ (plant only: the feedforward leaves it out, §5)
  double force_limit = 0;  // actuator saturation, the DAC's full scale (0: none)
};

/// The decoupled feedforward of the fallback model: f = M·q̈ + g + C·atan(q̇)·2/π per actuator.
Vec feedforward(const std::vector<AxisDynamics>& model, const Vec& qd, const Vec& qdd);

/// Per-actuator numbers for a robot description. With [dynamics]: the drives' force limits,
/// Coulomb and viscous friction, and the principal inertia and gravity load at home (empty
/// arm). Without: unit inertia, a force limit of 3× what the axis's maximum acceleration
/// needs, gravity on q1–q3 of a quarter of it, Coulomb friction of 5 % of it.
std::vector<AxisDynamics> default_dynamics(const kin::RobotInfo& info);
std::vector<AxisDynamics> default_dynamics(const kin::Robot& robot);

/// Quantisation as the board protocol sends it: an actuator value as encoder counts,
/// round(q · counts per internal unit) clamped to the 32-bit range; a force as a 16-bit DAC
/// value, round(f / limit · 32767) clamped to ±32767 (0 when the limit is not positive or f is
/// not finite); and back. The servo emulator, the board driver and the emulated board all use
/// these (one code path: wire.cpp).
std::int32_t to_counts(const kin::ActuatorSpec& a, double q);
std::int16_t to_dac(double f, double limit);
double from_dac(std::int16_t dac, double limit);

/// The carriage's drive, the servo emulator's chosen numbers (above ServoEmulator), which the
/// board protocol scales the carriage's feedforward by and the board checks it against: with
/// m the [carriage] mass (lbf·s²/in; m·g lbf of weight) and ā = max(amax, dmax),
///     force_limit F = 2·(m·g + m·ā)   (the DAC's full scale: twice holding it at its largest acceleration)
///     coulomb     C = 0.005·m·g       (the guides)
struct CarriageDrive {
  double mass = 0, weight = 0, force_limit = 0, coulomb = 0;
};
CarriageDrive carriage_drive(const kin::CarriageSpec& spec);
/// The carriage's position (in) as encoder counts: round(c · counts_per_unit), clamped to the
/// 32-bit range (0 when not finite), as to_counts for an actuator.
std::int32_t to_counts(const kin::CarriageSpec& spec, double c);

/// Which feedforward the trajectory task sends (`upsrun --feedforward`).
enum class FeedforwardMode {
  Off,     // none
  Paper,   // Cheng §5: principal inertia and gravity of joints 1–6, Coulomb friction
  Full,    // the whole rigid-body model: M(q)q̈, Coriolis and centrifugal, g(q), Coulomb
};
std::string_view feedforward_mode_name(FeedforwardMode m);   // "off", "paper", "full"
std::optional<FeedforwardMode> parse_feedforward_mode(std::string_view s);

/// The feedforward the trajectory task sends with each set point (Cheng §5, Eqs. 47–48), in
/// actuator force units (lbf, lbf·in), from the robot's rigid-body model (kin::Dynamics) at the
/// set point's (q, q̇, q̈) and the program's declared payload:
///
///   full:   f = M_q(q)·q̈ + b_q(q, q̇) + C·atan(q̇)·2/π, with M_q = JᵀM(φ)J + R and
///           b_q = Jᵀ·(c(φ, φ̇) + g(φ) + M(φ)·J̇q̇) (kin::Dynamics: Newton–Euler, virtual work)
///   paper:  for actuators 1–6 only the principal inertia M_q,ii·q̈_i and the gravity of joints
///           1–6 mapped by virtual work, (Jᵀ·[g_1..g_6, 0..0])_i; for joint 3 only the crank's
///           own inertia I₃ (Cheng: "only the inertia of the crank ... is considered"), so
///           f₃ = (I₃·φ̈₃ + g₃)·∂φ₃/∂q₃ with φ̈₃ = ∂φ₃/∂q₃·q̈₃ (Eq. 48); Coulomb friction on
///           every actuator; Coriolis, centrifugal and viscous terms left out, as in §5
///   off:    f = 0
///
/// Without [dynamics] (generic robots) paper and full are the decoupled fallback
/// (rt::feedforward). Pure and allocation-free: the trajectory task calls it every tick.
class Feedforward {
 public:
  Feedforward(const kin::Robot& robot, FeedforwardMode mode);
  FeedforwardMode mode() const { return mode_; }
  /// f for the set point (q, q̇, q̈) with `payload_lb` declared.
  void compute(const Vec& q, const Vec& qd, const Vec& qdd, double payload_lb, Vec& f) const;
  Vec operator()(const Vec& q, const Vec& qd, const Vec& qdd, double payload_lb = 0) const {
    Vec f;
    compute(q, qd, qdd, payload_lb, f);
    return f;
  }
  /// The per-actuator numbers (force limits: the DAC's full scale).
  const std::vector<AxisDynamics>& axes() const { return axes_; }

 private:
  FeedforwardMode mode_;
  std::optional<kin::Dynamics> dyn_;
  std::vector<AxisDynamics> axes_;
};

/// What the emulated servos did since start(): per actuator, the following error at every
/// servo sample (the board's reference against its encoder, in the axis's internal unit and
/// in counts), its RMS, and how many samples the output was saturated.
struct ServoStats {
  Vec max_error, max_error_counts, sum_sq_error;
  Vec saturated;   // samples
  long samples = 0;
  double carriage_max_error = 0;   // the carriage's largest following error (in; 0 without one)
  double carriage_max_error_counts = 0;   // the same in counts
  double carriage_sum_sq_error = 0;       // Σ e² over the samples (in²), for its RMS
  long carriage_saturated = 0;            // samples its output was saturated
};

/// What the emulated plant is, beyond the robot's model (ServoEmulator).
struct ServoOptions {
  double package_lb = 0;             // what the plant carries at the TCP (lb)
  double coulomb_scale = 1.25;       // the plant's Coulomb friction / the model's
  double stiction_scale = 1.5;       // break-away level / the plant's Coulomb friction
  bool update_every_sample = false;  // the inertia and bias every sample (reference mode)
  /// Called after every servo sample with the time (s), and per axis the reference, the
  /// measured position (internal units) and the output (force units). Null: none.
  std::function<void(double t, const Vec& cmd, const Vec& measured, const Vec& u)> on_sample;
};

/// The servo boards, emulated sample by sample as the hardware is (Cheng §5, §6).
///
/// Input, as the board protocol carries it: each trajectory cycle a target in encoder counts
/// and a feedforward in DAC counts per axis (to_counts, to_dac: the same code as the wire).
/// Each axis runs, at every servo sample T_s (1 ms), the PID law of the Galil boards on counts:
///
///     r_k   = round(c₁ + τ(c₂ − c₀)/2 + τ²(c₂ − 2c₁ + c₀)/2),  τ = k/N
///                                                        the target interpolated over the
///                                                        cycle's N = T_t/T_s samples by the
///                                                        parabola through the last three
///                                                        targets c₀, c₁, c₂ (second-order
///                                                        contour mode), k = 0..N−1, whole counts
///     y_k   = round(q_k · counts per unit)              the encoder
///     e_k   = r_k − y_k
///     u_k   = sat(round(Kp·e_k + Ki·Σe + Kd·(e_k − e_{k−1}) + d_prev + (d_new − d_prev)·k/N))
///
/// in DAC counts (d: the feedforward's, interpolated linearly), saturating at ±32767 (the
/// integral then holds: anti-windup); the DAC's u·F/32767 is held over the sample (zero-order
/// hold). Why a parabola: a linear interpolation of the targets is the trajectory's chord,
/// which lies q̈·T_t²/8 from it (3.4 mils at Listing 1's 26.5 in/s²) — a reference the
/// acceleration feedforward, which drives the arm along the curve, would be fought over;
/// the parabola through three targets is within q⃛·T_t³ of the curve, and exact at them.
///
/// Gains, per axis, are placed for the axis's principal inertia m at home with the arm empty
/// (AxisDynamics::inertia), for the continuous loop m·s³ + K_d s² + K_p s + K_i:
///     (s² + 2ω s + ω²)(s + ω/4),  ω = 2π·8 Hz:  K_d = 2.25 m ω, K_p = 1.5 m ω², K_i = 0.25 m ω³
/// — a critically damped pair at 8 Hz and a real integral pole at 2 Hz; in counts and DAC
/// counts, K·32767/(F·c) with c the counts per unit, F the force limit, and T_s folded into
/// Ki and Kd. The loop's step response (with the zeros of the PID: 18 % overshoot) and ramp
/// response are tested against these poles.
///
/// The plant is the rigid-body model of the robot (kin::Dynamics) in actuator space, coupled:
///     M_q(q)·q̈ = u − b_q(q, q̇) − f(q̇),
/// with the package the plant carries (Options::package_lb, which the program need not have
/// declared) and friction the feedforward does not know: Coulomb C·sign(q̇) at
/// Options::coulomb_scale times the model's C, static friction (an axis at rest stays at rest
/// while |u_i − b_i| ≤ Options::stiction_scale·C), viscous V·q̇. Per sample the force is held
/// and the rigid body integrated exactly for it (zero-order hold of a double integrator:
/// q̇' = q̇ + T·a, q' = q + T·q̇ + T²/2·a, a = M_q⁻¹·w); friction is evaluated at the sample's
/// start, an axis whose velocity would reverse comes to rest where its velocity reaches zero.
/// M_q⁻¹ and b_q (gravity, Coriolis, centrifugal, J̇q̇) are evaluated once per trajectory cycle
/// at its start (Options::update_every_sample: every sample, the reference against which that
/// is measured, docs/performance.md). Without [dynamics] the plant is the decoupled fallback
/// model with 10 % more inertia and 2 % of F of viscous friction at vmax.
///
/// The carriage (a robot with [carriage]) is one more axis of the same law, outside the arm's
/// coupled model (it carries the whole arm up and down; the arm's motion, at rest during a
/// carriage move, does not load it): its encoder at [carriage] counts_per_unit, the same
/// parabolic interpolation and PID on counts with the gains placed for its mass m ([carriage]
/// mass: the carriage and the arm), the feedforward Command::carriage_ff in DAC counts of its
/// force limit F, and the plant
///     m·c̈ = u − m·g − C·sign(ċ)     (at rest held while |u − m·g| ≤ 1.5·C),
/// with its own chosen numbers: F = 2·(m·g + m·max(amax, dmax)) — twice what holding it and its
/// largest acceleration take — and C = 0.5 % of its weight (the guides). It trips like an actuator.
///
/// A trip (an axis's error beyond `kFollowingErrorCounts`, or a state that is not finite)
/// is what a servo board does on its error limit: from that sample on the amplifiers are off
/// (u = 0) and the brakes hold every axis where it stopped (q̇ = 0, q held), new set points
/// are ignored, and every digital output is switched off and stays off. Only start() — a new
/// session — clears it.
class ServoEmulator : public Driver {
 public:
  using Options = ServoOptions;
  /// The decoupled fallback plant (no rigid-body model).
  explicit ServoEmulator(const kin::RobotInfo& info);
  ServoEmulator(const kin::RobotInfo& info, std::vector<AxisDynamics> model);
  /// The robot's rigid-body plant when its description has [dynamics] (else the fallback).
  /// The robot must outlive the emulator.
  explicit ServoEmulator(const kin::Robot& robot, Options opt = {});
  ServoEmulator(const kin::Robot& robot, std::vector<AxisDynamics> model, Options opt = {});
  std::string name() const override { return "servo emulator"; }
  /// The arm stands at q: re-seat the servos there, and clear a trip.
  void start(const Vec& q) override;
  /// Quantises the set point and the feedforward (to_counts, to_dac) and sends them.
  /// Ignored once tripped.
  void send(const Command& c) override;
  /// What the board receives: targets in encoder counts and feedforward in DAC counts.
  void send_counts(long tick, const std::int32_t* target, const std::int16_t* feedforward);
  /// What the board receives for the carriage, after send_counts: its target in encoder
  /// counts and its feedforward in DAC counts of its force limit (send() puts there what it
  /// quantises). Ignored without a carriage, or once tripped.
  void send_carriage_counts(std::int32_t target, std::int16_t feedforward);
  void clock(double dt_seconds) override;
  const Vec& measured() const override;
  int count() const override { return io_.count(); }
  /// Ignored once tripped (the outputs are held off).
  void set_output(int n, bool on) override {
    if (fault_.empty()) io_.set_output(n, on);
  }
  bool output(int n) const override { return fault_.empty() && io_.output(n); }
  bool input(int n) const override { return io_.input(n); }
  void advance(double seconds) override { io_.advance(seconds); }
  std::optional<double> next_event() const override { return io_.next_event(); }
  EmulatedIo& io() { return io_; }
  /// Trips when an axis's following error exceeds `kFollowingErrorCounts` encoder counts or
  /// its state stops being finite, as a servo board's error limit does: a DriverFault
  /// (board tripped) naming the axis and the tick.
  std::optional<DriverFault> fault() const override;
  bool settled() const override;
  void skip(long cycles) override;
  /// The carriage's axis, when the robot has a [carriage].
  bool carries_carriage() const override { return car_.present; }
  void start_carriage(double c) override;
  double measured_carriage() const override;
  /// The carriage's gains (as gains()) and force limit F (lbf), for tests.
  void carriage_gains(double& kp, double& ki, double& kd, double& force_limit) const;
  /// The carriage's last servo sample: its reference and encoder (in) and the DAC's output
  /// (lbf); zeros without a carriage. Read between samples (the servo trace).
  void carriage_sample(double& reference, double& encoder, double& drive) const;
  /// The axis that tripped (from 0), −1 when none has.
  int fault_axis() const { return fault_axis_; }
  static constexpr double kFollowingErrorCounts = 1000;

  const std::vector<AxisDynamics>& model() const { return model_; }
  const Options& options() const { return opt_; }
  void set_package(double lb) { opt_.package_lb = lb; have_model_ = false; }
  /// Called after every servo sample (Options::on_sample).
  void on_sample(std::function<void(double, const Vec&, const Vec&, const Vec&)> f) { opt_.on_sample = std::move(f); }
  /// Largest |reference − encoder| seen per axis since start, at every servo sample
  /// (internal units).
  Vec max_following_error() const { return stats().max_error; }
  ServoStats stats() const;
  /// Servo samples run since start.
  long samples() const { return samples_; }
  /// The gains in DAC counts per encoder count (per count·sample for Ki, per count/sample
  /// for Kd), for tests.
  void gains(int axis, double& kp, double& ki, double& kd) const;

 private:
  void init(std::vector<AxisDynamics> model);
  void update_model();
  void sample();
  template <int N>
  void sample_axes();
  void trip(int axis, double err_counts);
  void sample_carriage();
  bool carriage_settled() const;
  const kin::RobotInfo& info_;
  std::optional<kin::Dynamics> dyn_;
  Options opt_;
  std::vector<AxisDynamics> model_;
  int n_ = 0;
  int per_cycle_ = 32;                 // N = T_t / T_s
  int k_ = 0;                          // the sample within the cycle
  double servo_dt_ = 0.001, due_ = 0;  // T_s, and the time since the last sample
  // Per axis (structure of arrays).
  struct Axes {
    Vec cpi, icpi, kp, ki, kd, dac_force;                  // counts/unit and its inverse, gains, F/32767
    Vec coulomb, stiction, viscous;                        // the plant's friction
    Vec q, qd, integral, prev_e, u;                        // state (u: DAC counts)
    Vec c_prev, c_from, c_to, d_from, d_to;                // targets (counts), feedforward (DAC)
    Vec r1, r2;                                            // the cycle's parabola (counts)
    Vec y, r;                                              // last encoder reading, reference
  } ax_, cycle_start_;
  bool have_cycle_start_ = false;
  // The plant's configuration-dependent model, at q_model_.
  kin::Matrix minv_;
  Vec bias_, q_model_, phi_seed_;
  bool have_model_ = false;
  kin::Dynamics::ActuatorModel am_;
  long samples_ = 0;
  ServoStats stats_;
  EmulatedIo io_;
  mutable Vec measured_;   // what measured() last returned
  // The carriage's axis (the law above the class), in counts and DAC counts like the others.
  struct CarriageAxis {
    bool present = false;
    double cpi = 1, kp = 0, ki = 0, kd = 0, dac_force = 0, force = 0, mass = 0, weight = 0, coulomb = 0, stiction = 0;
    double q = 0, qd = 0, integral = 0, prev_e = 0, u = 0;
    double c_prev = 0, c_from = 0, c_to = 0, d_from = 0, d_to = 0, r1 = 0, r2 = 0, y = 0, r = 0;
    double max_error_counts = 0;
    bool idle = false;   // the last sample changed nothing and the cycle's inputs are constant: the next changes nothing either
    bool operator==(const CarriageAxis&) const = default;
  } car_, car_start_;
  bool car_saturated_ = false;   // the carriage's last sample saturated its output (its stats)
  FaultText fault_;   // the trip's wording (made on the clock thread: no allocation)
  int fault_axis_ = -1;
  long tick_ = 0;   // of the set point in force
};

/// The servo-board protocol on the wire (docs/driver-protocol.md), version 4. Little-endian.
/// Every datagram starts with a magic and a version at the same offsets, so a peer of
/// another version is recognised rather than misparsed, and — from version 3 on — ends with
/// the CRC-32C (Castagnoli, RFC 3720 §B.4) of every byte before it, so that a datagram
/// damaged on the way is dropped and counted like a lost one, never believed.
///
///   request (controller → board), 44 + 10(n + m) bytes:
///     u32 magic "UPSR", u16 version, u16 flags (bit 0: start, bit 1: end), u64 nonce, u32 seq,
///     u32 outputs, i64 tick, u32 period_us (the controller's trajectory period in wall-clock
///     µs), u16 n, u16 m (carriage axes: 0 or 1; version 3's reserved field), n × { i32 target
///     (counts), i32 velocity (counts/s), i16 feedforward (DAC counts) }, m × the carriage's
///     { i32 target, i32 velocity, i16 feedforward } (the same block), u32 crc32c
///   answer (board → controller), 44 + 4(n + m) bytes:
///     u32 magic "UPSA", u16 version, u16 status, u64 nonce, u32 seq (both echoed),
///     u32 inputs, u32 outputs (as the board drives them), u16 n, u16 axis (the axis the
///     status is about, from 1; n + 1: the carriage; 0: none), u16 reason (why a set point or
///     start was refused), u16 m (version 3's reserved field), u32 period_us (the board's),
///     n × i32 measured, m × i32 the carriage's measured counts, u32 crc32c
///
/// A version-4 datagram without a carriage (m = 0) is a version-3 one but for its version
/// field. Version 1 (magic "UPSq" / "UPSa"), version 2 (the same magics, no CRC) and version 3
/// (the same layout, m reserved 0) are recognised only to be refused.
namespace wire {
inline constexpr std::uint32_t kRequestMagic = 0x52535055;     // "UPSR"
inline constexpr std::uint32_t kAnswerMagic = 0x41535055;      // "UPSA"
inline constexpr std::uint32_t kV1RequestMagic = 0x71535055;   // "UPSq"
inline constexpr std::uint32_t kV1AnswerMagic = 0x61535055;    // "UPSa"
inline constexpr std::uint16_t kVersion = 4;
inline constexpr std::size_t kRequestHeader = 40, kAnswerHeader = 40, kCrcBytes = 4;
/// The most axes a datagram may carry; more is malformed (and fixed storage suffices).
inline constexpr std::size_t kMaxAxes = 64;
/// The most carriage axes a datagram may carry (the cell has one carriage).
inline constexpr std::size_t kMaxCarriages = 1;
/// n arm axes and m carriage axes (0 or 1).
inline constexpr std::size_t request_size(std::size_t n, std::size_t m = 0) { return kRequestHeader + 10 * (n + m) + kCrcBytes; }
inline constexpr std::size_t answer_size(std::size_t n, std::size_t m = 0) { return kAnswerHeader + 4 * (n + m) + kCrcBytes; }
/// The largest datagram of this version (a receive buffer of this size takes any).
inline constexpr std::size_t kMaxDatagram = request_size(kMaxAxes, kMaxCarriages);
// Request flags.
inline constexpr std::uint16_t kStart = 1;   // the arm stands at these counts: re-seat the servos
inline constexpr std::uint16_t kEnd = 2;     // the controller is done: end the session (no cycle)
// Answer status bits.
inline constexpr std::uint16_t kTripped = 1;          // the servos have tripped: amplifiers off, brakes on
inline constexpr std::uint16_t kRefused = 2;          // a start refused (another session; the board still stopping)
inline constexpr std::uint16_t kBadRequest = 4;       // a request it cannot follow (axis count, period, travel)
inline constexpr std::uint16_t kBadVersion = 8;       // a request of another protocol version
inline constexpr std::uint16_t kSetPointRefused = 16; // a set point failed the board's checks: not executed
inline constexpr std::uint16_t kLinkLostStop = 32;    // the watchdog fired: no valid request for W periods
inline constexpr std::uint16_t kStopping = 64;        // the board is bringing the axes to rest itself
/// Why the board refused (the answer's `reason`).
enum class Reason : std::uint16_t {
  None = 0,
  Travel = 1,         // a target beyond the axis's travel
  Step = 2,           // a step from the last target the axis's vmax cannot make in one period
  Velocity = 8,       // a commanded velocity beyond the axis's vmax
  Acceleration = 3,   // a change of step its acceleration limit cannot make in one period
  Feedforward = 4,    // a feedforward beyond what the axis's dynamics can need
  Pacing = 5,         // a set point sooner than the board's trajectory period allows
  Period = 6,         // a start whose trajectory period is not the board's
  Busy = 7,           // a start while the board is still bringing the axes to rest
  CarriageWithArm = 9,   // the carriage moving in a set point in which an arm axis moves too
};
/// "beyond its travel", "a step too large", ...; for messages.
std::string_view reason_name(Reason r);

/// CRC-32C (Castagnoli polynomial 0x1EDC6F41, reflected, initial value and final xor
/// 0xFFFFFFFF): crc32c("123456789") = 0xE3069283.
/// The processor's CRC32 instruction where it has one (SSE 4.2), else crc32c_bytewise.
std::uint32_t crc32c(const unsigned char* p, std::size_t n);
/// The same, a byte at a time from a 256-entry table: the portable reference.
std::uint32_t crc32c_bytewise(const unsigned char* p, std::size_t n);

/// Fields as on the wire. `target`, `velocity`, `feedforward` and `measured` hold one value per axis; a
/// decoder whose vectors have capacity kMaxAxes never allocates.
struct Request {
  std::uint16_t version = kVersion;
  std::uint16_t flags = 0;
  std::uint64_t nonce = 0;
  std::uint32_t seq = 0;
  std::uint32_t outputs = 0;
  std::int64_t tick = 0;
  std::uint32_t period_us = 0;
  std::vector<std::int32_t> target;
  std::vector<std::int32_t> velocity;      // the set point's velocity, counts/s (missing ones: 0)
  std::vector<std::int16_t> feedforward;   // as many as targets (missing ones: 0)
  /// The carriage's block (m = 1), after the arm's axes: its set point in encoder counts
  /// ([carriage] counts_per_unit), velocity in counts/s, feedforward in DAC counts of its
  /// drive's force limit (carriage_drive). Without a carriage (m = 0) the three are 0.
  bool carriage = false;
  std::int32_t carriage_target = 0, carriage_velocity = 0;
  std::int16_t carriage_feedforward = 0;
};
struct Answer {
  std::uint16_t version = kVersion;
  std::uint16_t status = 0;
  std::uint64_t nonce = 0;
  std::uint32_t seq = 0;
  std::uint32_t inputs = 0, outputs = 0;
  std::uint16_t axis = 0;                 // from 1; 0: none
  Reason reason = Reason::None;
  std::uint32_t period_us = 0;
  std::vector<std::int32_t> measured;
  bool carriage = false;                  // m = 1: the carriage's encoder counts follow
  std::int32_t carriage_measured = 0;
};
enum class Decoded {
  Ok,
  NotOurs,        // too short for a header, or another magic: not the protocol at all
  Version1,       // the first protocol version (no session): refused
  OtherVersion,   // the magic, but another version (the field is filled in)
  Malformed,      // intact, but a length that does not match its axis count, or too many axes
  Corrupt,        // the CRC-32C does not match: damaged on the way
};
/// Into `out` (at least request_size(n) / answer_size(n) bytes); the datagram's length, or 0
/// when it does not fit or has more than kMaxAxes axes. Never allocates.
std::size_t encode(const Request& r, unsigned char* out, std::size_t capacity);
std::size_t encode(const Answer& a, unsigned char* out, std::size_t capacity);
/// The same, as a new vector (tests, tools; not for the clock thread).
std::vector<unsigned char> encode(const Request& r);
std::vector<unsigned char> encode(const Answer& a);
Decoded decode(const unsigned char* p, std::size_t n, Request& r);
Decoded decode(const unsigned char* p, std::size_t n, Answer& a);
}  // namespace wire

/// The set points over UDP to a servo board (docs/driver-protocol.md): one request per
/// trajectory cycle carrying each axis's target in encoder counts, its feedforward in DAC
/// counts (±32767 = ± the axis's force limit) and the digital outputs — and, for a robot with
/// a [carriage], the carriage's target, velocity and feedforward (version 4); the board
/// answers with the encoder counts it measured (the carriage's too) and its inputs.
///
/// It runs on the controller's clock and never waits there. Law of one trajectory cycle
/// (T_t of robot time, T_t / time_scale of wall time), with T_c the clock period:
///
///     send(c)     encodes the request into a buffer the driver owns and transmits it
///                 (non-blocking): transmission 1.
///     clock(T_c)  takes any datagram that has come (a zero-timeout receive); while the
///                 answer has not come, transmits the same request again once T_t/4 has
///                 passed since the last transmission: at most kTransmissions per cycle
///                 (at 0, T_t/4, T_t/2, 3T_t/4; the board answers a repeat from its cache).
///     at T_t      (the clock period that completes the cycle) no answer: DriverFault
///                 LinkLost, reported by fault() at the cycle's end; measured() keeps the
///                 last answer's positions. Except once in a row: a cycle that had less than
///                 half its wall period (T_t / 2·time_scale) since its first transmission —
///                 a clock catching up on periods it was late for — keeps its request open
///                 into the next cycle, whose answer or its own may come there (the board
///                 executes both in order), if no other request is still open then;
///                 measured() keeps the last answer's positions for that tick. No answer to
///                 either by the next cycle's end is the lost link.
///
/// The driver accepts only the answer to its current request (nonce and seq, CRC-32C intact);
/// every other datagram is dropped and counted. An answer is believed only after its checks:
/// its axis count, the PlausibilityCheck of its counts, outputs as asked, a status the driver
/// knows. It never sends faster than its period: each send is held to the generic cell-rate
/// law (ITU-T I.371's virtual scheduling) with increment T = T_t / time_scale of wall time and
/// tolerance kBurstPeriods·T — a set point sent earlier than TAT − kBurstPeriods·T, where the
/// theoretical arrival time TAT advances by T from max(now, TAT) at each conforming send, is
/// not sent: DriverFault Pacing. So over any interval of length L at most L/T + kBurstPeriods
/// + 1 set points go out, whatever the caller does.
///
/// A session: the first start() picks a random 64-bit nonce (std::random_device) that every
/// request carries; later starts re-seat the servos within the same session; the destructor
/// ends the session (one datagram, not awaited), so the next controller may start at once.
/// start() is not on the clock: it blocks up to `start_timeout_ms` for each of three tries,
/// and throws; a start where the last one seated the servos, with nothing sent since, changes
/// nothing and sends nothing (upsrun starts the board once to see that it is there, and the
/// controller starts it again at its first tick). Every fault is a DriverFault: no answer (LinkLost), the board's trip
/// (BoardTripped), a set point the board refused (SetPointRefused), the board's watchdog stop
/// (LostLinkStop), an implausible answer, a refused session, a protocol mismatch (another
/// version, axis count or trajectory period), a send the pacing law forbids (Pacing).
/// The cycle's path (send, clock, measured, fault while none) never allocates.
class NetDriver : public Driver {
 public:
  NetDriver(const kin::RobotInfo& info, std::vector<AxisDynamics> model, const std::string& host, int port,
            int start_timeout_ms = 200, double time_scale = 1.0);
  ~NetDriver() override;
  NetDriver(const NetDriver&) = delete;
  NetDriver& operator=(const NetDriver&) = delete;
  std::string name() const override { return "board at " + where_; }
  void start(const Vec& q) override;
  void send(const Command& c) override;
  void clock(double dt_seconds) override;
  const Vec& measured() const override { return measured_; }
  std::optional<DriverFault> fault() const override { return fault_; }
  /// The carriage (a robot with [carriage]) is on the wire from version 4: its set point,
  /// velocity and feedforward in every request, its encoder counts in every answer.
  bool carries_carriage() const override { return carriage_.has_value(); }
  void start_carriage(double c) override;
  double measured_carriage() const override { return measured_carriage_; }
  /// I/O n (from 1) is bit n − 1 of the protocol's 32-bit words.
  int count() const override { return 32; }
  void set_output(int n, bool on) override;
  bool output(int n) const override { return n >= 1 && n <= 32 && (outputs_ >> (n - 1) & 1u); }
  bool input(int n) const override { return n >= 1 && n <= 32 && (inputs_ >> (n - 1) & 1u); }
  /// A real board's inputs may change at any time.
  bool external() const override { return true; }

  static constexpr int kTransmissions = 4;    // per trajectory cycle, T_t/4 apart
  static constexpr int kBurstPeriods = 2;     // the pacing law's tolerance, in periods

  /// The session's nonce (0 before the first start).
  std::uint64_t session_nonce() const { return nonce_; }
  /// The sequence number of the last request sent.
  std::uint32_t last_seq() const { return seq_; }
  /// Datagrams received and not taken as the answer: out of the session, late, malformed,
  /// corrupt (those are also counted on their own).
  long dropped_answers() const { return dropped_; }
  /// Datagrams whose CRC-32C did not match.
  long corrupt_answers() const { return corrupt_; }
  /// Requests sent again within their cycle (or start) for want of an answer.
  long retransmissions() const { return retransmissions_; }
  /// The digital outputs as the board last reported driving them.
  std::uint32_t board_outputs() const { return board_outputs_; }
  /// The trajectory period in wall-clock µs that the requests carry (T_t / time scale).
  std::uint32_t period_us() const { return period_us_; }
  /// The current request has its answer (or the cycle ended in a fault, or was squeezed).
  bool answered() const { return !awaiting_; }
  /// Cycles the controller's clock squeezed below half their wall period whose answer the
  /// driver let come in the next cycle.
  long squeezed_cycles() const { return late_cycles_; }

 private:
  void transmit();
  void receive_all();
  // Takes one datagram; true when it was the answer to the current request (or a fault).
  bool take(std::size_t len);
  void fail(const DriverFault& f);
  const kin::RobotInfo& info_;
  std::vector<AxisDynamics> model_;
  std::string where_;
  int fd_ = -1;
  int start_timeout_ms_;
  double cycle_;                  // T_t, seconds of robot time
  std::uint32_t period_us_;       // T_t / time scale, µs of wall time
  double period_wall_;            // the same, seconds
  std::uint64_t nonce_ = 0;
  std::uint32_t seq_ = 0, outputs_ = 0, inputs_ = 0, board_outputs_ = 0;
  long dropped_ = 0, corrupt_ = 0, retransmissions_ = 0;
  PlausibilityCheck plausible_;
  Vec measured_;
  std::optional<kin::CarriageSpec> carriage_;   // the robot's [carriage], when it has one
  CarriageDrive carriage_drive_;
  std::int32_t carriage_at_ = 0;                // where start_carriage put it (counts)
  double measured_carriage_ = 0;                // in, the last answer's
  std::int32_t seated_carriage_ = 0;
  std::optional<DriverFault> fault_;
  // The cycle in progress.
  bool awaiting_ = false, starting_ = false;
  long tick_ = -1;
  double elapsed_ = 0, since_tx_ = 0;   // robot time since send() and since the last transmission
  int transmissions_ = 0;
  long dropped_in_cycle_ = 0, corrupt_in_cycle_ = 0;
  double tat_ = 0;                      // the pacing law's theoretical arrival time (wall seconds)
  bool paced_ = false;                  // tat_ is set (a set point went out since the start)
  bool seated_ = false;                 // a start was answered and nothing has been sent since
  std::vector<std::int32_t> seated_at_; // where it seated the servos
  double sent_at_ = 0;                  // wall time of the cycle's first transmission
  // The request of a cycle the clock squeezed, whose answer may still come in the next one.
  bool late_ = false;
  std::uint32_t late_seq_ = 0, late_outputs_ = 0;
  long late_tick_ = -1;
  long late_cycles_ = 0;
  std::size_t late_len_ = 0;
  unsigned char late_tx_[wire::kMaxDatagram] = {};
  // Buffers the driver owns: the request being sent, a datagram received, the answer decoded.
  wire::Request req_;
  wire::Answer ans_;
  std::size_t tx_len_ = 0;
  unsigned char tx_[wire::kMaxDatagram] = {};
  unsigned char rx_[wire::kMaxDatagram + 16] = {};
};

/// The feedforward a board accepts with a set point (reason 4 of the protocol when it does
/// not): what the axis can be asked at that set point by any of the trajectory task's modes
/// (rt::Feedforward: off, paper, full), with margin for the quantisation. DAC counts f_i, the
/// force limit F_i (the DAC's full scale), ā_j = max(amax_j, dmax_j), C_i the drive's Coulomb
/// friction:
///
///   always          −32767 ≤ f_i ≤ 32767   (−32768 is outside the DAC's range: no controller
///                                           makes it, to_dac clamps to ±32767)
///   rigid-body      at the set point's q = target/c and q̇ = velocity/c, for the payloads
///   model           P ∈ {0, P_max} (the description's payload_max: a program may declare any
///   ([dynamics])    payload in between, and the board is not told which), with M_q(q; P),
///                   b_q(q, q̇; P) (kin::Dynamics: M_q = JᵀMJ + R, b_q the gravity, Coriolis,
///                   centrifugal and J̇q̇ terms) and γ(q; P) = Jᵀ·[g_1..g_6, 0..0] (the paper's
///                   gravity of joints 1–6, Cheng §5):
///                     full's range   b_i ± Σ_j |M_q,ij|·ā_j           (every |q̈_j| ≤ ā_j)
///                     paper's range  γ_i ± M_q,ii·ā_i  (actuators 1–6; the crank's own inertia
///                                    of Eq. 48 is less than M_q,33)
///                   [l_i, u_i] the hull of both ranges at both payloads and of 0 (off, and
///                   the wrist's paper feedforward, which is friction alone); centre
///                   z_i = (l_i + u_i)/2, half-width h_i = (u_i − l_i)/2, and
///                     |f_i·F_i/32767 − z_i| ≤ 1.25·(h_i + C_i) + 2·F_i/32767
///                   (25 % over the model, as every check of the board allows; Coulomb
///                   friction C·atan(q̇)·2/π is at most C; 2 DAC counts of quantisation).
///                   The hull's ends are exact: M_q and b_q are affine in P (the payload is a
///                   point mass and a box's inertia, both ∝ P), so b_i + Σ_j |M_q,ij|·ā_j is
///                   convex in P and its largest value is at P = 0 or P_max (and the least
///                   of b_i − Σ_j |M_q,ij|·ā_j likewise). A set point whose configuration the
///                   model cannot evaluate (the direct map fails) is refused.
///   decoupled       (no [dynamics]: AxisDynamics M_i, g_i, C_i, F_i, as before)
///   fallback          |f_i·F_i/32767 − g_i| ≤ 1.25·(M_i·ā_i + C_i) + 2·F_i/32767
///
/// Not thread-safe (a workspace of its own): one per board.
class FeedforwardBound {
 public:
  /// The rigid-body law when the description has [dynamics], the decoupled one otherwise,
  /// with default_dynamics(robot)'s force limits. The robot must outlive the bound.
  explicit FeedforwardBound(const kin::Robot& robot);
  /// The decoupled law for `model`.
  FeedforwardBound(const kin::RobotInfo& info, std::vector<AxisDynamics> model);
  FeedforwardBound(FeedforwardBound&&) noexcept;
  ~FeedforwardBound();
  /// The DAC counts [lo_i, hi_i] accepted on each axis at the set point (q, q̇), internal
  /// units (lo > hi: nothing is). False when the model cannot be evaluated there.
  bool bounds(const Vec& q, const Vec& qd, Vec& lo, Vec& hi) const;
  /// The first axis (from 0) whose feedforward f (DAC counts) is outside its bounds at the
  /// set point, or −1; every axis when the model cannot be evaluated (0).
  int check(const Vec& q, const Vec& qd, const std::int16_t* f) const;
  bool rigid_body() const;
  const std::vector<AxisDynamics>& axes() const { return axes_; }
  static constexpr double kMargin = 1.25;
  static constexpr double kQuantisationDac = 2;

 private:
  struct Work;
  const kin::RobotInfo& info_;
  std::vector<AxisDynamics> axes_;
  std::unique_ptr<Work> work_;
};

/// An emulated servo board on the other side of the protocol: a ServoEmulator behind a UDP
/// socket on the loopback interface, for tests and for `upsboard`.
///
/// Its servos are the in-process emulator's own code: built from a kin::Robot, the robot's
/// rigid-body plant when its description has [dynamics] (carrying Options::package_lb, a
/// package the controller need not know), else the decoupled fallback; built from a
/// RobotInfo, the fallback. Each executed request's targets (counts) and feedforward (DAC
/// counts) go to ServoEmulator::send_counts as the wire carried them (the carriage's to
/// send_carriage_counts), so a run through the
/// board and the same set points on an in-process ServoEmulator are the same servo cycles.
///
/// Its servos run cycle by cycle: each executed request's set point runs for one trajectory
/// cycle of servo samples, then the board answers. It also keeps a wall clock of its own,
/// with period T = T_t / time_scale, for the pacing law and the watchdog.
///
/// Sessions. A start request opens a session when there is none, or when the live one has
/// had no request for `takeover_seconds`; the session is bound to the start's nonce and to
/// the sender's address and port, and the start's period must be the board's T (else it is
/// refused: Reason::Period). In a session the board executes a request only when it comes
/// from that address and port, with that nonce and the next sequence number; a request with
/// the last sequence number (a retransmission) gets the cached answer again, without another
/// servo cycle; everything else is dropped and counted. A start from anyone else while the
/// session is live is refused (answered with the refused bit, and counted).
///
/// Checks. Before it executes a set point the board checks it against each axis i (c_i
/// counts per internal unit, travel [min_i, max_i], limits vmax_i, amax_i, dmax_i, its model's
/// inertia M_i, gravity g_i, Coulomb friction C_i and force limit F_i; T_t the trajectory
/// period; t(k) the target of this request, t(k−1) and t(k−2) those before, the start's
/// standing for both at first):
///
///     min_i·c_i − 1 ≤ t_i(k) ≤ max_i·c_i + 1                                  (travel)
///     |t_i(k) − t_i(k−1)| ≤ 1.25·vmax_i·T_t·c_i + 2                           (step)
///     |v_i(k)| ≤ 1.25·vmax_i·c_i + 2                                          (velocity, counts/s)
///     |t_i(k) − 2t_i(k−1) + t_i(k−2)| ≤ 1.25·max(amax_i, dmax_i)·T_t²·c_i + 2  (acceleration)
///     f_i(k) within FeedforwardBound's law at (t(k), v(k))                    (feedforward)
///
/// — with the rigid-body model (a board built from a kin::Robot whose description has
/// [dynamics]) the feedforward any of the trajectory task's modes can ask at that set point,
/// at any payload up to payload_max, with 25 % margin; with the decoupled fallback
/// |f_i(k)·F_i/32767 − g_i| ≤ 1.25·(M_i·max(amax_i, dmax_i) + C_i) + 2·F_i/32767 — and that it conforms to the pacing law (NetDriver's, with tolerance kBurstPeriods·T).
///
/// The carriage (a robot with [carriage]; axis n + 1 in the answer): every request must carry
/// its block (m = 1; m = 0 to a board with a carriage, or 1 to one without, is a request it
/// cannot follow), checked by the same travel, step, velocity and acceleration laws with the
/// [carriage]'s travel, vmax, amax, dmax and counts_per_unit; its feedforward f (DAC counts
/// of carriage_drive's F) against the hull [l, u] of m·g ± m·ā and of 0 (the trajectory
/// task's m·(c̈ + g), or none), centre z, half-width h:
///     |f·F/32767 − z| ≤ 1.25·(h + C) + 2·F/32767,  −32767 ≤ f ≤ 32767        (feedforward)
/// and never together with the arm: with "moves" meaning a target other than the last
/// executed one or a velocity other than 0, a set point in which the carriage moves and any
/// arm axis moves is refused (Reason::CarriageWithArm, axis n + 1) — the controller moves the
/// carriage with the arm at rest only. A start beyond the carriage's travel is refused.
///
/// A set point that fails is not executed: the board answers it with kSetPointRefused, the
/// reason and the axis, and brings the axes to rest itself (below).
///
/// Watchdog. While it follows set points, a session that sends no valid request for
/// W = `watchdog_periods` periods T (wall time) has lost its link: the board brings the axes
/// to rest itself, and answers every later request of the session with kLinkLostStop.
///
/// Its own stop (a lost link, a refused set point, a session ended while the axes move):
/// from the last executed target t(k) and its commanded velocity v(k), each axis
/// decelerates at its own dmax_i, one trajectory cycle per period T of wall time:
///
///     v_i(j) = sign(v_i)·max(0, |v_i(j−1)| − dmax_i·T_t·c_i),  t_i(j) = t_i(j−1) + (v_i(j−1) + v_i(j))·T_t/2
///
/// (clamped to the travel) — the carriage too, at its own dmax, with the feedforward m·(c̈ + g)
/// — then kSettleCycles cycles on the last target so the servos come
/// to rest, then no more cycles: the axes stay where they stopped, as brakes hold them
/// (IEC 60204-1 stop category 1). Only a new session's start clears it; a start while the
/// axes are still being brought to rest is refused (Reason::Busy).
///
/// Once the servos trip, the board answers every request of the session with the trip bit
/// and the held position, runs no more servo cycles, follows no set point and drives no
/// output, until a new session's start re-seats it. A request of the session with the end
/// flag ends it: the board answers it (without a cycle) and is free for the next start.
class ServoBoard {
 public:
  /// Long enough that a live controller still retrying is never displaced; short enough
  /// that a restarted controller takes the board over at once.
  static constexpr double kTakeoverSeconds = 2.0;
  static constexpr int kWatchdogPeriods = 3;
  static constexpr int kSettleCycles = 8;
  static constexpr double kLimitMargin = 1.25;
  static constexpr int kBurstPeriods = NetDriver::kBurstPeriods + 1;   // one more: the network's jitter
  struct Options {
    int port = 0;                                  // 127.0.0.1:port (0: any free port)
    double takeover_seconds = kTakeoverSeconds;
    double time_scale = 1.0;                       // the board's period is T_t / time_scale
    int watchdog_periods = kWatchdogPeriods;
    double package_lb = 0;                         // what the rigid-body plant carries (lb)
  };
  /// Binds 127.0.0.1:port (0: any free port; port() tells which). The decoupled fallback
  /// plant and feedforward check.
  ServoBoard(const kin::RobotInfo& info, int port = 0, double takeover_seconds = kTakeoverSeconds);
  ServoBoard(const kin::RobotInfo& info, const Options& opt);
  /// The robot's own plant and feedforward check: rigid-body with [dynamics], else the
  /// fallback (as ServoEmulator(robot)). The robot must outlive the board.
  ServoBoard(const kin::Robot& robot, const Options& opt);
  ~ServoBoard();
  ServoBoard(const ServoBoard&) = delete;
  ServoBoard& operator=(const ServoBoard&) = delete;
  int port() const { return port_; }
  /// Answers requests (and runs its own stops) until stop() or until `idle_seconds` pass
  /// without a session's request (≤ 0: never). Runs its thread at SCHED_FIFO where it may.
  void serve(double idle_seconds = 0);
  void stop() { stop_ = true; }
  /// Requests executed: starts and set points of a session, each once.
  long requests() const { return stats_.executed; }
  /// What the board did with the datagrams it received, and its own stops.
  struct Stats {
    long executed = 0;          // starts and set points of a session, executed once each
    long retransmitted = 0;     // the last request again: answered from the cache
    long out_of_session = 0;    // another nonce or sender, not a start: dropped
    long out_of_order = 0;      // the session's, but not the next or the last seq: dropped
    long refused = 0;           // starts refused (another session live, the board still stopping)
    long sessions = 0;          // sessions opened (a takeover included)
    long ended = 0;             // sessions the controller ended
    long malformed = 0;         // not a whole request (or not the protocol): dropped
    long corrupt = 0;           // the CRC-32C did not match: dropped
    long other_version = 0;     // a request of another protocol version (1 and 2 included): refused
    long set_points_refused = 0;  // set points that failed the board's checks (or the pacing law)
    long watchdog_stops = 0;    // sessions whose link was lost while following
    long own_cycles = 0;        // cycles of the board's own stops (ramp and settling)
  };
  /// Safe to call while serve() runs on another thread.
  Stats stats() const;
  /// Called (on serve()'s thread) with a line for the operator: a session opened or taken
  /// over, a start refused, a peer of another version, a trip, a refused set point, a lost
  /// link. Set before serve().
  void on_event(std::function<void(const std::string&)> f) { log_ = std::move(f); }
  /// Called (on serve()'s thread) after every servo sample with the targets of the cycle in
  /// force (counts), the encoder positions (the emulator's measured(), internal units) and
  /// whether the cycle is one of the board's own stop. For tests. Set before serve().
  void on_sample(std::function<void(const std::vector<std::int32_t>& target, const Vec& measured, bool own)> f) {
    sample_ = std::move(f);
  }
  ServoEmulator& servo() { return servo_; }
  /// The board's trajectory period T in wall-clock µs.
  std::uint32_t period_us() const { return period_us_; }

 private:
  struct Counters {
    std::atomic<long> executed{0}, retransmitted{0}, out_of_session{0}, out_of_order{0}, refused{0}, sessions{0},
        ended{0}, malformed{0}, corrupt{0}, other_version{0}, set_points_refused{0}, watchdog_stops{0}, own_cycles{0};
  };
  void open();
  const kin::RobotInfo& info_;
  ServoEmulator servo_;
  FeedforwardBound ff_bound_;
  std::optional<Feedforward> own_ff_;   // the own stop's feedforward, rigid-body (payload 0)
  Options opt_;
  int fd_ = -1, port_ = 0;
  std::uint32_t period_us_ = 0;
  std::atomic<bool> stop_{false};
  Counters stats_;
  std::function<void(const std::string&)> log_;
  std::function<void(const std::vector<std::int32_t>&, const Vec&, bool)> sample_;
};

}  // namespace ups::rt

// The cell view's server: HTTP and WebSocket on one port (libwebsockets), the JSON API, the
// token and the pendant. The only file of ups that sees the wire; the run is cell.cpp's.
//
// Threads. lws runs its event loop on the thread that called serve(); nothing else calls
// into lws but lws_cancel_service (a ticker thread, every 20 ms, wakes the loop to drain the
// clock thread's ring and send the ticks to every WebSocket client). The cell's worker thread
// is the planning task; the controller's clock thread only pushes into the ring.
#include <libwebsockets.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "cell.hpp"
#include "ups/view.hpp"

#ifndef UPS_VERSION
#define UPS_VERSION "0"
#endif
#ifndef UPS_VIEW_PAGE_DIR
#define UPS_VIEW_PAGE_DIR ""
#endif

namespace ups::view {

using json = nlohmann::ordered_json;
namespace fs = std::filesystem;

// UPS_VIEW_PAGE_DIR from the environment; else the installed page beside the program
// (PREFIX/bin/upsrun → PREFIX/share/ups/view); else the source tree's, as built.
std::string default_page_dir() {
  if (const char* env = std::getenv("UPS_VIEW_PAGE_DIR"); env && *env) return env;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = exe.parent_path().parent_path() / "share/ups/view";
    if (fs::is_regular_file(installed / "index.html", ec)) return installed.string();
  }
  return UPS_VIEW_PAGE_DIR;
}

std::pair<std::string, int> parse_listen(const std::string& spec) {
  auto bad = [&] { return session::Failure(session::Exit::Usage, "--serve " + spec + ": expected [HOST:]PORT (PORT 0 to 65535)"); };
  std::string host = "127.0.0.1", port = spec;
  const auto colon = spec.rfind(':');
  if (colon != std::string::npos) {
    host = spec.substr(0, colon);
    port = spec.substr(colon + 1);
    if (host.size() > 2 && host.front() == '[' && host.back() == ']') host = host.substr(1, host.size() - 2);
    if (host.empty()) throw bad();
  }
  if (port.empty() || port.size() > 5 || port.find_first_not_of("0123456789") != std::string::npos) throw bad();
  const int p = std::stoi(port);
  if (p > 65535) throw bad();
  return {host, p};
}

namespace {

bool loopback(const std::string& host) {
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

std::string random_token() {
  std::random_device rd;
  std::string t;
  static const char* hex = "0123456789abcdef";
  for (int i = 0; i < 8; ++i) {
    unsigned v = rd();
    for (int k = 0; k < 4; ++k) t += hex[(v >> (k * 8)) & 15], t += hex[(v >> (k * 8 + 4)) & 15];
  }
  return t;
}

const char* mime(const std::string& path) {
  const std::string ext = fs::path(path).extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json") return "application/json";
  if (ext == ".png") return "image/png";
  if (ext == ".svg") return "image/svg+xml";
  return "application/octet-stream";
}

double ext(const kin::ActuatorSpec& a, double v) { return kin::to_external(a.unit, v); }

json vec3(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }
// A point of the arm's drawing in the world with the carriage at c (T_b^w(c) = Tz(c)·T_b^w,
// Eq. 23's b_z): the skeleton is drawn on [base], the carriage at 0.
Eigen::Vector3d raised(const Eigen::Vector3d& v, double c) { return v + Eigen::Vector3d(0, 0, c); }

// One connection: an HTTP transaction (request, response) or a WebSocket client.
struct Conn {
  std::string id;
  bool ws = false;
  // HTTP
  std::string uri, body, resp, ctype;
  int status = 200;
  bool post = false, headers_sent = false;
  bool dynamic = false;   // a response of ours (not a file lws is sending)
  std::size_t sent = 0;
  // WebSocket
  std::string rx;
  std::deque<std::string> out;
  bool jogging = false;
  std::chrono::steady_clock::time_point alive;
};

class Server {
 public:
  Server(Cell& cell, std::string host, int port, std::string page_dir, std::ostream& log)
      : cell_(cell), host_(std::move(host)), page_(std::move(page_dir)), log_(log), token_(random_token()) {
    lws_set_log_level(LLL_ERR, [](int, const char* line) { std::fprintf(stderr, "upsrun: lws: %s", line); });
    protocols_[0] = {"ups", &Server::callback, sizeof(void*), 65536, 0, nullptr, 0};
    protocols_[1] = {nullptr, nullptr, 0, 0, 0, nullptr, 0};
    lws_context_creation_info info{};
    info.options = LWS_SERVER_OPTION_EXPLICIT_VHOSTS | LWS_SERVER_OPTION_DISABLE_IPV6 * (host_.find(':') == std::string::npos);
    info.gid = -1;
    info.uid = -1;
    info.user = this;
    info.protocols = protocols_;
    ctx_ = lws_create_context(&info);
    if (!ctx_) throw session::Failure(session::Exit::Io, "cannot start the web server");
    info.port = port;
    info.iface = host_ == "localhost" ? "127.0.0.1" : host_.c_str();
    info.vhost_name = "ups";
    info.keepalive_timeout = 5;
    info.timeout_secs = 30;
    vhost_ = lws_create_vhost(ctx_, &info);
    if (!vhost_) {
      lws_context_destroy(ctx_);
      throw session::Failure(session::Exit::Io, "cannot listen on " + host_ + ":" + std::to_string(port));
    }
    port_ = lws_get_vhost_listen_port(vhost_);
    const auto& r = cell_.robot();
    seed_ = kin::Vec::Zero(r.num_joints());
    std::ostringstream o;
    session::describe_robot(r, o);
    robot_json_ = o.str();
    if (const auto& c = r.info().carriage) last_c_ = last_mc_ = c->home;   // where a session starts it
    idle_state();
  }
  ~Server() {
    if (ctx_) lws_context_destroy(ctx_);
  }

  int port() const { return port_; }
  const std::string& token() const { return token_; }

  // Serves until `quit` is set (a signal).
  void run(const std::atomic<int>& quit) {
    std::atomic<bool> done{false};
    std::thread ticker([&] {
      while (!done) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        lws_cancel_service(ctx_);
      }
    });
    while (quit.load() == 0) lws_service(ctx_, 50);
    done = true;
    ticker.join();
  }

 private:
  static int callback(lws* wsi, lws_callback_reasons reason, void* user, void* in, size_t len) {
    lws_context* c = lws_get_context(wsi);
    auto* self = c ? static_cast<Server*>(lws_context_user(c)) : nullptr;
    if (!self) return 0;
    try {
      return self->on(wsi, reason, user, in, len);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "upsrun: cell view: internal error: %s\n", e.what());
      return -1;
    }
  }

  Conn& conn(lws* wsi) {
    auto it = conns_.find(wsi);
    if (it == conns_.end()) {
      it = conns_.emplace(wsi, Conn{}).first;
      it->second.id = "c" + std::to_string(++next_id_);
    }
    return it->second;
  }

  int on(lws* wsi, lws_callback_reasons reason, void*, void* in, size_t len) {
    switch (reason) {
      case LWS_CALLBACK_HTTP: {
        Conn& k = conn(wsi);
        k.uri = in ? static_cast<const char*>(in) : "/";
        k.body.clear();
        k.resp.clear();
        k.headers_sent = false;
        k.sent = 0;
        k.status = 200;
        k.post = lws_hdr_total_length(wsi, WSI_TOKEN_POST_URI) > 0;
        k.dynamic = false;
        if (k.post) return 0;   // the body comes next
        return get(wsi, k);
      }
      case LWS_CALLBACK_HTTP_BODY: {
        Conn& k = conn(wsi);
        if (k.body.size() + len > 65536) return -1;
        k.body.append(static_cast<const char*>(in), len);
        return 0;
      }
      case LWS_CALLBACK_HTTP_BODY_COMPLETION: {
        Conn& k = conn(wsi);
        if (k.uri == "/api/pose") return respond(wsi, k, 200, "application/json", pose(k.body));
        if (k.uri != "/api/command") return respond(wsi, k, 404, "application/json", R"({"ok":false,"error":"no such resource"})");
        json reply;
        int code = 200;
        try {
          const json req = json::parse(k.body);
          const std::string client = req.value("client", std::string("http-") + k.id);
          reply = command(client, req, false, code);
        } catch (const json::exception& e) {
          code = 400;
          reply = {{"ok", false}, {"error", std::string("bad request: ") + e.what()}};
        }
        return respond(wsi, k, code, "application/json", reply.dump());
      }
      case LWS_CALLBACK_HTTP_WRITEABLE: return write_http(wsi, conn(wsi));
      case LWS_CALLBACK_HTTP_FILE_COMPLETION:   // a file is sent: the connection takes the next request
        return lws_http_transaction_completed(wsi) ? -1 : 0;
      case LWS_CALLBACK_ESTABLISHED: {
        Conn& k = conn(wsi);
        k.ws = true;
        k.id = "ws" + std::to_string(next_id_);
        k.out.push_back(json{{"type", "hello"}, {"client", k.id}, {"version", UPS_VERSION}}.dump());
        k.out.push_back(status_json().dump());
        k.out.push_back(last_state_);
        lws_callback_on_writable(wsi);
        return 0;
      }
      case LWS_CALLBACK_RECEIVE: {
        Conn& k = conn(wsi);
        k.rx.append(static_cast<const char*>(in), len);
        if (k.rx.size() > 65536) return -1;
        if (!lws_is_final_fragment(wsi) || lws_remaining_packet_payload(wsi) > 0) return 0;
        json reply;
        int code = 200;
        try {
          const json req = json::parse(k.rx);
          reply = command(k.id, req, true, code);
          if (req.contains("id")) reply["id"] = req["id"];
        } catch (const json::exception& e) {
          reply = {{"ok", false}, {"error", std::string("bad request: ") + e.what()}};
        }
        k.rx.clear();
        reply["type"] = "reply";
        k.out.push_back(reply.dump());
        lws_callback_on_writable(wsi);
        return 0;
      }
      case LWS_CALLBACK_SERVER_WRITEABLE: {
        Conn& k = conn(wsi);
        if (k.out.empty()) return 0;
        std::string& m = k.out.front();
        std::vector<unsigned char> buf(LWS_PRE + m.size());
        std::copy(m.begin(), m.end(), buf.begin() + LWS_PRE);
        if (lws_write(wsi, buf.data() + LWS_PRE, m.size(), LWS_WRITE_TEXT) < static_cast<int>(m.size())) return -1;
        k.out.pop_front();
        if (!k.out.empty()) lws_callback_on_writable(wsi);
        return 0;
      }
      case LWS_CALLBACK_CLOSED:
      case LWS_CALLBACK_CLOSED_HTTP:
      case LWS_CALLBACK_WSI_DESTROY: {
        auto it = conns_.find(wsi);
        if (it == conns_.end()) return 0;
        closed(it->second);
        conns_.erase(it);
        return 0;
      }
      case LWS_CALLBACK_EVENT_WAIT_CANCELLED:
        pump();
        return 0;
      default: return 0;
    }
  }

  // A client has gone: a jog it was holding stops, and the pendant is free again.
  void closed(const Conn& k) {
    if (!k.ws) return;
    if (k.jogging) cell_.jog_release();
    if (holder_ == k.id) {
      holder_.clear();
      broadcast(status_json().dump());
    }
  }

  // ---- HTTP ----
  int respond(lws* wsi, Conn& k, int status, const char* ctype, std::string body) {
    k.status = status;
    k.ctype = ctype;
    k.resp = std::move(body);
    k.sent = 0;
    k.headers_sent = false;
    k.dynamic = true;
    lws_callback_on_writable(wsi);
    return 0;
  }

  int write_http(lws* wsi, Conn& k) {
    if (!k.dynamic) return 0;
    if (!k.headers_sent) {
      unsigned char buf[LWS_PRE + 1024];
      unsigned char *start = buf + LWS_PRE, *p = start, *end = buf + sizeof buf - 1;
      if (lws_add_http_common_headers(wsi, static_cast<unsigned>(k.status), k.ctype.c_str(), k.resp.size(), &p, end))
        return 1;
      static const char nostore[] = "no-store";
      if (lws_add_http_header_by_token(wsi, WSI_TOKEN_HTTP_CACHE_CONTROL, reinterpret_cast<const unsigned char*>(nostore),
                                       sizeof nostore - 1, &p, end))
        return 1;
      if (lws_finalize_write_http_header(wsi, start, &p, end)) return 1;
      k.headers_sent = true;
      if (k.resp.empty()) {
        k.dynamic = false;
        return lws_http_transaction_completed(wsi) ? -1 : 0;
      }
      lws_callback_on_writable(wsi);
      return 0;
    }
    const std::size_t chunk = std::min<std::size_t>(k.resp.size() - k.sent, 32768);
    std::vector<unsigned char> buf(LWS_PRE + chunk);
    std::copy(k.resp.begin() + static_cast<long>(k.sent), k.resp.begin() + static_cast<long>(k.sent + chunk), buf.begin() + LWS_PRE);
    const bool last = k.sent + chunk == k.resp.size();
    if (lws_write(wsi, buf.data() + LWS_PRE, chunk, last ? LWS_WRITE_HTTP_FINAL : LWS_WRITE_HTTP) != static_cast<int>(chunk))
      return 1;
    k.sent += chunk;
    if (last) {
      k.dynamic = false;
      return lws_http_transaction_completed(wsi) ? -1 : 0;
    }
    lws_callback_on_writable(wsi);
    return 0;
  }

  int serve_file(lws* wsi, Conn& k, const fs::path& file) {
    std::error_code ec;
    if (!fs::is_regular_file(file, ec)) return respond(wsi, k, 404, "text/plain", "not found: " + k.uri + "\n");
    const int n = lws_serve_http_file(wsi, file.c_str(), mime(file.string()), nullptr, 0);
    if (n < 0 || (n > 0 && lws_http_transaction_completed(wsi))) return -1;
    return 0;
  }

  int get(lws* wsi, Conn& k) {
    const std::string& u = k.uri;
    if (u == "/api/robot") return respond(wsi, k, 200, "application/json", robot_json_);
    // The state and the status as of one look at the cell (pump: the status first, then every
    // tick the ring holds): a status that says the run has ended comes with its last set point.
    if (u == "/api/state") return pump(), respond(wsi, k, 200, "application/json", last_state_);
    if (u == "/api/status") return pump(), respond(wsi, k, 200, "application/json", last_status_);
    if (u == "/api/view") return respond(wsi, k, 200, "application/json", view_json().dump());
    if (u == "/api/program") {
      json j{{"script", cell_.config().script}, {"text", cell_.program_text()}, {"positions", cell_.config().positions}};
      return respond(wsi, k, 200, "application/json", j.dump());
    }
    if (u == "/api/segments") return respond(wsi, k, 200, "application/json", segments_json().dump());
    if (u == "/api/trace") return respond(wsi, k, 200, "application/json", trace_json());
    if (u == "/api/frames") {   // ?index=I: the state of the I-th tick of the recorded run
      char buf[32];
      const char* v = lws_get_urlarg_by_name(wsi, "index=", buf, sizeof buf);
      long i = -1;
      if (v) i = std::strtol(v, nullptr, 10);
      if (i < 0 || i >= static_cast<long>(trace_.size()))
        return respond(wsi, k, 404, "application/json", R"({"ok":false,"error":"no such tick in the recorded run"})");
      return respond(wsi, k, 200, "application/json", state_json(trace_[static_cast<std::size_t>(i)], false, false));
    }
    if (u.rfind("/api/", 0) == 0) return respond(wsi, k, 404, "application/json", R"({"ok":false,"error":"no such resource"})");
    // The page and the npm packages it is built from; nothing outside those folders.
    if (u.find("..") != std::string::npos) return respond(wsi, k, 404, "text/plain", "not found\n");
    if (page_.empty()) return respond(wsi, k, 404, "text/plain", "upsrun was built without the cell view's page\n");
    fs::path file;
    if (u == "/" || u == "/index.html") file = fs::path(page_) / "index.html";
    else if (u.rfind("/vendor/", 0) == 0) file = fs::path(page_) / "node_modules" / u.substr(8);
    else file = fs::path(page_) / u.substr(1);
    return serve_file(wsi, k, file);
  }

  // ---- commands ----
  // Every command that moves the arm or changes a run needs the token and the pendant; stop
  // is open to every client; watching needs nothing.
  json command(const std::string& client, const json& req, bool ws, int& code) {
    const std::string cmd = req.value("cmd", std::string());
    auto fail = [&](int c, const std::string& why) {
      code = c;
      return json{{"ok", false}, {"error", why}};
    };
    auto done = [&](const std::string& why) {
      if (!why.empty()) return fail(409, why);
      broadcast(status_json().dump());
      return json{{"ok", true}};
    };
    if (cmd == "stop") {
      cell_.stop();
      return done("");
    }
    if (cmd == "jog_stop") {   // releasing a jog is a stop: open as well
      cell_.jog_release();
      for (auto& [w, k] : conns_)
        if (k.id == client) k.jogging = false;
      return done("");
    }
    if (cmd == "jog_alive") {
      for (auto& [w, k] : conns_)
        if (k.id == client) k.alive = std::chrono::steady_clock::now();
      return json{{"ok", true}};
    }
    static const char* moving[] = {"take", "release", "run", "pause", "resume", "jog", "teach", "override"};
    if (std::find_if(std::begin(moving), std::end(moving), [&](const char* m) { return cmd == m; }) == std::end(moving))
      return fail(400, "unknown command '" + cmd + "'");
    if (req.value("token", std::string()) != token_) return fail(403, "'" + cmd + "' needs the session's token (in the URL upsrun --serve printed)");
    if (cmd == "take") {
      if (!holder_.empty() && holder_ != client && !req.value("force", false))
        return fail(409, "the pendant is held by " + holder_ + "; take it over explicitly");
      holder_ = client;
      return done("");
    }
    if (holder_.empty()) holder_ = client;   // a free pendant goes to the first to command
    if (holder_ != client) return fail(409, "the pendant is held by " + holder_ + "; take it over explicitly");
    if (cmd == "release") {
      holder_.clear();
      return done("");
    }
    if (cmd == "run") return done(cell_.run_program());
    if (cmd == "pause") {
      cell_.pause();
      return done("");
    }
    if (cmd == "resume") {
      cell_.resume();
      return done("");
    }
    if (cmd == "teach") return done(cell_.teach(req.value("name", std::string())));
    if (cmd == "override") return fail(501, "the speed override needs a rate setting of the controller, which this build does not have; jogs take their own fraction of speed");
    // jog
    JogRequest j;
    const std::string space = req.value("space", std::string("actuator"));
    if (space == "actuator") j.space = JogSpace::Actuator;
    else if (space == "joint") j.space = JogSpace::Joint;
    else if (space == "cartesian") j.space = JogSpace::Cartesian;
    else return fail(400, "jog: space is actuator, joint or cartesian");
    j.axis = req.value("axis", 0);
    j.dir = req.value("dir", 1) < 0 ? -1 : 1;
    j.continuous = req.value("continuous", false);
    j.step = req.value("step", 1.0);
    j.fraction = req.value("fraction", 0.2);
    if (j.continuous && !ws) return fail(400, "a continuous jog needs the WebSocket: a lost connection must be able to stop it");
    const std::string why = cell_.jog(j);
    if (why.empty() && j.continuous)
      for (auto& [w, k] : conns_)
        if (k.id == client) k.jogging = true, k.alive = std::chrono::steady_clock::now();
    return done(why);
  }

  // ---- state ----
  json status_json() const { return status_json(cell_.status()); }
  json status_json(const CellStatus& s) const {
    return json{{"type", "status"}, {"busy", s.busy},     {"job", s.job},       {"run", s.run},
                {"paused", s.paused}, {"faulted", s.faulted}, {"outcome", s.outcome}, {"exit", s.exit},
                {"stop", s.stop},     {"holder", holder_},  {"output", s.output}, {"dropped", s.dropped}};
  }

  json view_json() const {
    const auto& r = cell_.robot();
    kin::Vec phi = seed_;
    const kin::Skeleton sk = r.skeleton(phi);
    json pr = json::array(), rods = json::array();
    for (bool b : sk.prismatic) pr.push_back(b);
    for (const auto& rod : sk.rods) rods.push_back(rod.name);
    return json{{"version", UPS_VERSION}, {"tick_ms", r.info().timing.tick_ms}, {"prismatic", pr}, {"rods", rods},
                {"script", cell_.config().script}, {"time_scale", time_scale_}};
  }

  json segments_json() const {
    json a = json::array();
    for (const auto& s : cell_.segments()) {
      a.push_back({{"index", s.index}, {"line", s.line}, {"command", s.command}, {"start_tick", s.start_tick},
                   {"accel_ticks", s.accel_ticks}, {"slew_ticks", s.slew_ticks}, {"decel_ticks", s.decel_ticks},
                   {"blend_ticks", s.blend_ticks}, {"end_tick", s.end_tick}});
    }
    return json{{"segments", a}};
  }

  // The state of one set point, in external units, as /api/state and the stream give it:
  // the set point in the three spaces and the arm drawn there (frames, rods, tool axis), and
  // the arm drawn where the driver measured it (m_frames, m_rods). `live`: seeded by the
  // previous tick's joints (the stream); otherwise cold (a replayed tick).
  std::string state_json(const TickSample& s, bool running, bool live = true) {
    const auto& r = cell_.robot();
    const auto& acts = r.info().actuators;
    kin::Vec q(s.n), m(s.n);
    for (int i = 0; i < s.n; ++i) q[i] = s.q[i], m[i] = s.m[i];
    json jq = json::array(), jm = json::array(), jqd = json::array(), jqdd = json::array(), jphi = json::array();
    for (int i = 0; i < s.n; ++i) {
      jq.push_back(ext(acts[i], s.q[i]));
      jm.push_back(ext(acts[i], s.m[i]));
      jqd.push_back(ext(acts[i], s.qd[i]));
      jqdd.push_back(ext(acts[i], s.qdd[i]));
    }
    json j{{"type", "state"}, {"tick", s.tick}, {"run", s.run}, {"segment", s.segment}, {"blending", s.blending},
           {"line", live ? s.line : 0}, {"running", running}, {"q", jq}, {"m", jm}, {"qd", jqd}, {"qdd", jqdd}};
    if (r.info().carriage) j["carriage"] = s.c, j["m_carriage"] = s.mc;   // (in) the base rides on it
    kin::Vec phi;
    if (r.direct(q, phi, live && have_seed_ ? &seed_ : nullptr)) {
      if (live) seed_ = phi, have_seed_ = true;
      for (int i = 0; i < r.num_joints(); ++i) jphi.push_back(kin::to_external(r.info().joints[i].unit, phi[i]));
      const kin::Skeleton sk = r.skeleton(phi);
      const Eigen::Vector3d a = kin::to_rxyz(sk.tcp.linear());
      j["phi"] = jphi;
      j["tcp"] = {{"rxyz", {kin::rad2deg(a[0]), kin::rad2deg(a[1]), kin::rad2deg(a[2])}},
                  {"vect", vec3(raised(sk.tcp.translation(), s.c))}};
      draw(sk, s.c, j, "frames", "rods");
      j["tool_axis"] = vec3(sk.tcp.linear().col(2));
    } else {
      j["phi"] = nullptr;
      j["tcp"] = nullptr;
    }
    kin::Vec mphi;
    if (r.direct(m, mphi, live && have_mseed_ ? &mseed_ : nullptr)) {
      if (live) mseed_ = mphi, have_mseed_ = true;
      draw(r.skeleton(mphi), s.mc, j, "m_frames", "m_rods");
    }
    return j.dump();
  }

  // POST /api/pose {"q": [...], "m": [...]}: the state of a set point given in external units
  // (a replayed trace's row); computes only, moves nothing.
  std::string pose(const std::string& body) {
    try {
      const json req = json::parse(body);
      const auto& acts = cell_.robot().info().actuators;
      TickSample s;
      s.n = cell_.robot().num_actuators();
      const auto q = req.at("q").get<std::vector<double>>();
      const auto m = req.contains("m") ? req.at("m").get<std::vector<double>>() : q;
      if (static_cast<int>(q.size()) != s.n || static_cast<int>(m.size()) != s.n)
        return json{{"ok", false}, {"error", "q (and m) need one value per actuator"}}.dump();
      for (int i = 0; i < s.n; ++i) {
        s.q[i] = kin::to_internal(acts[i].unit, q[i]);
        s.m[i] = kin::to_internal(acts[i].unit, m[i]);
        s.qd[i] = s.qdd[i] = 0;
      }
      s.tick = req.value("tick", 0L);
      s.c = req.value("c", 0.0);          // the carriage's set point and measured (a trace's c, mc)
      s.mc = req.value("mc", s.c);
      return state_json(s, false, false);
    } catch (const json::exception& e) {
      return json{{"ok", false}, {"error", std::string("bad request: ") + e.what()}}.dump();
    }
  }

  // The drawing of a skeleton with the carriage at c (in): every point raised by c.
  static void draw(const kin::Skeleton& sk, double c, json& j, const char* frames, const char* rods) {
    json fr = json::array(), rd = json::array();
    for (const auto& f : sk.frames) fr.push_back(vec3(raised(f.translation(), c)));
    fr.push_back(vec3(raised(sk.tcp.translation(), c)));
    for (const auto& rod : sk.rods) rd.push_back({rod.a.x(), rod.a.y(), rod.a.z() + c, rod.b.x(), rod.b.y(), rod.b.z() + c});
    j[frames] = fr;
    j[rods] = rd;
  }

  void idle_state() {
    TickSample s;
    const kin::Vec q = cell_.commanded();
    s.n = static_cast<int>(q.size());
    s.tick = last_tick_;
    s.line = last_line_;
    for (int i = 0; i < s.n; ++i) s.q[i] = s.m[i] = q[i], s.qd[i] = s.qdd[i] = 0;
    s.c = last_c_;
    s.mc = last_mc_;
    last_state_ = state_json(s, false);
  }

  void broadcast(const std::string& m) {
    for (auto& [w, k] : conns_)
      if (k.ws) {
        if (k.out.size() > 512) k.out.pop_front();   // a slow client loses the oldest states
        k.out.push_back(m);
        lws_callback_on_writable(w);
      }
  }

  // The ticker's wake-up: the clock thread's ticks to every client, the run's recording, the
  // status when it changed, and the jog's dead-man check.
  void pump() {
    TickSample s;
    const CellStatus st = cell_.status();
    bool any = false;
    while (cell_.pop(s)) {
      any = true;
      if (s.run != trace_run_) {
        trace_run_ = s.run;
        trace_.clear();
      }
      if (trace_.size() < 400000) trace_.push_back(s);
      last_tick_ = s.tick;
      last_line_ = s.line;
      last_c_ = s.c;
      last_mc_ = s.mc;
      last_state_ = state_json(s, st.busy);
      broadcast(last_state_);
    }
    const std::string sj = status_json(st).dump();
    if (sj != last_status_) {
      last_status_ = sj;
      if (!any && !st.busy) idle_state(), broadcast(last_state_);
      broadcast(sj);
    }
    const auto now = std::chrono::steady_clock::now();
    for (auto& [w, k] : conns_)
      if (k.jogging) {
        if (!st.busy || st.job != "jog") k.jogging = false;
        else if (now - k.alive > std::chrono::seconds(2)) {
          k.jogging = false;
          cell_.jog_release();   // the page stopped answering: the dead-man releases the jog
        }
      }
  }

  std::string trace_json() const {
    const auto& acts = cell_.robot().info().actuators;
    std::string out = "{\"run\":" + std::to_string(trace_run_) + ",\"tick_ms\":" +
                      std::to_string(cell_.robot().info().timing.tick_ms) + ",\"rows\":[";
    bool first = true;
    char buf[64];
    const bool carriage = cell_.robot().info().carriage.has_value();
    for (const auto& s : trace_) {
      if (!first) out += ',';
      first = false;
      out += '[' + std::to_string(s.tick) + ',' + std::to_string(s.segment) + ',' + (s.blending ? '1' : '0');
      for (const double* v : {s.q, s.qd, s.qdd, s.m})
        for (int i = 0; i < s.n; ++i) {
          std::snprintf(buf, sizeof buf, ",%.9g", ext(acts[i], v[i]));
          out += buf;
        }
      if (carriage) {   // the carriage's set point and measured (in)
        std::snprintf(buf, sizeof buf, ",%.9g,%.9g", s.c, s.mc);
        out += buf;
      }
      out += ']';
    }
    out += "]}";
    return out;
  }

 public:
  double time_scale_ = 1;

 private:
  Cell& cell_;
  std::string host_, page_;
  [[maybe_unused]] std::ostream& log_;   // where the server's own notes would go (none yet)
  std::string token_;
  lws_protocols protocols_[2];
  lws_context* ctx_ = nullptr;
  lws_vhost* vhost_ = nullptr;
  int port_ = 0;
  std::map<lws*, Conn> conns_;
  int next_id_ = 0;
  std::string holder_;
  std::string robot_json_, last_state_, last_status_;
  mutable kin::Vec seed_, mseed_;
  bool have_seed_ = false, have_mseed_ = false;
  long last_tick_ = 0;
  int last_line_ = 0;
  double last_c_ = 0, last_mc_ = 0;   // the carriage where the last tick left it (in)
  int trace_run_ = 0;
  std::vector<TickSample> trace_;
};

}  // namespace

int serve(const ServeOptions& o, session::Streams io) {
  try {
    const auto [host, port] = parse_listen(o.listen);
    if (!o.run.trace_path.empty() || !o.run.plan_json_path.empty() || o.run.check || o.run.disasm || o.run.stop_after)
      throw session::Failure(session::Exit::Usage, "--serve takes --robot, --driver, --input, --loopback, --time-scale and a SCRIPT");
    if (o.run.script == "-") throw session::Failure(session::Exit::Usage, "--serve runs a program file, not standard input");
    if (!(o.run.time_scale > 0 && o.run.time_scale <= 1000)) throw session::Failure(session::Exit::Usage, "--time-scale: expected a number in (0, 1000]");
    std::unique_ptr<kin::Robot> robot = session::load_robot(o.run.robot_file);
    std::vector<session::InputEvent> inputs;
    for (const auto& spec : o.run.inputs) inputs.push_back(session::parse_input_event(spec));
    if (!o.run.script.empty()) {
      std::error_code ec;
      if (!fs::is_regular_file(o.run.script, ec)) throw session::Failure(session::Exit::Io, "cannot open '" + o.run.script + "'");
      lang::CompileOptions copt;
      copt.io_count = 32;
      auto compiled = lang::compile_file(o.run.script, *robot, copt);
      if (!compiled.program) {
        for (const auto& d : compiled.errors) io.err << lang::format(d);
        return session::code(session::Exit::Data);
      }
    }
    session::Drivers drivers = session::make_drivers(o.run.driver, *robot, inputs, o.run.loopback);
    Cell::Config cfg;
    cfg.time_scale = o.run.time_scale;
    cfg.script = o.run.script;
    cfg.positions = o.positions;
    cfg.memory_limit_mib = o.run.memory_limit_mib;
    if (cfg.positions.empty())
      cfg.positions = o.run.script.empty() ? "taught.ups" : (fs::path(o.run.script).parent_path() / "taught.ups").string();
    session::SignalGuard guard;
    auto cell = std::make_unique<Cell>(*robot, drivers, cfg, &session::SignalGuard::signal());
    const std::string page = o.page_dir.empty() ? default_page_dir() : o.page_dir;
    Server server(*cell, host, port, page, io.err);
    server.time_scale_ = o.run.time_scale;
    if (!loopback(host))
      io.err << "upsrun: warning: serving on " << host
             << ", not only this machine: anyone who can reach it can watch, and anyone with the token can move the arm\n";
    std::error_code ec;
    if (page.empty() || !fs::is_regular_file(fs::path(page) / "node_modules/three/build/three.module.js", ec))
      io.err << "upsrun: warning: the page's npm packages are missing (run scripts/setup.sh): the 3-D view and the plots will not load\n";
    const std::string h = host.find(':') != std::string::npos ? "[" + host + "]" : host;
    io.out << "cell view: http://" << h << ":" << server.port() << "/?token=" << server.token() << "\n";
    io.out << "  watch without the token: http://" << h << ":" << server.port() << "/ ; Ctrl-C ends (the arm comes to rest)\n";
    io.out.flush();
    server.run(session::SignalGuard::signal());
    const int sig = session::SignalGuard::signal().load();
    cell->shutdown();
    return sig == SIGTERM ? session::code(session::Exit::Terminate) : session::code(session::Exit::Ok);
  } catch (const session::Failure& f) {
    io.err << "upsrun: error: " << f.what() << "\n";
    return session::code(f.exit);
  } catch (const std::exception& e) {
    io.err << "upsrun: internal error: " << e.what() << "\n";
    return session::code(session::Exit::Software);
  }
}

}  // namespace ups::view

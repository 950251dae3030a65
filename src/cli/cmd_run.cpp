// `monoalt run --config config/field.yaml`: the live daemon, with the operator view or --headless.
#include <chrono>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <memory>
#include <sstream>

#include <spdlog/spdlog.h>

#include "cli/commands.hpp"
#include "cli/console_log.hpp"
#include "monoalt/runtime/daemon.hpp"
#include "monoalt/runtime/recorder.hpp"
#include "monoalt/runtime/settings.hpp"
#include "monoalt/ui/display.hpp"
#include "monoalt/ui/operator_view.hpp"
#include "monoalt/ui/overlay.hpp"

namespace monoalt::cli {
namespace {

struct RunArgs {
  std::string config, from_bundle, record, socket, log_file;
  std::vector<std::string> sets;
  bool headless = false;
};

std::string cameraYaml(const char* name, const runtime::CameraSettings& c) {
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o << name << ":\n  width: " << c.width << "\n  height: " << c.height << "\n  interlaced: "
    << (c.interlaced ? "true" : "false") << "\n  field: " << (c.field == vision::FieldParity::top ? "top" : "bottom")
    << "\n  focal_length_px: " << c.focal_length_px << "\n";
  if (c.principal_point_set) o << "  principal_point_px: [" << c.principal_point_px.x << ", " << c.principal_point_px.y << "]\n";
  return o.str();
}

ui::HudState hudOf(const runtime::DaemonStatus& s) {
  ui::HudState h;
  h.mode = control::modeName(s.mode);
  h.target_altitude_m = s.target_altitude_m;
  h.altitude_m = s.altitude_age_s <= 1.0 ? s.altitude_m : core::kNaN;
  h.roll_deg = s.roll_deg;
  h.pitch_v = s.pitch_v;
  h.roll_v = s.roll_v;
  h.pitch_failsafe = s.pitch_failsafe;
  h.roll_failsafe = s.roll_failsafe;
  char buf[160];
  std::snprintf(buf, sizeof buf, "%s, %.1f m/s, %zu fixes", s.gps_state.c_str(), s.gps_speed_mps, s.gps_fixes);
  h.gps = buf;
  for (auto [st, out] : {std::pair{&s.down, &h.down_stream}, std::pair{&s.forward, &h.forward_stream}}) {
    std::snprintf(buf, sizeof buf, "%s %.1f fps, latency %.2f ms median %.2f ms p99, %llu drops", st->up ? "up" : "DOWN",
                  st->fps, st->latency_median_ms, st->latency_p99_ms, static_cast<unsigned long long>(st->drops));
    *out = buf;
  }
  h.alarms = s.alarms;
  h.recording = s.recording;
  return h;
}

cv::Mat renderView(const runtime::ViewState& v) {
  cv::Mat down, forward;
  if (!v.down.image.empty()) {
    down = ui::toBgr(v.down.image);
    if (v.has_motion) ui::drawMotionField(down, v.motion, v.down_row_scale);
  }
  if (!v.forward.image.empty()) {
    forward = ui::toBgr(v.forward.image);
    if (v.has_skyline) ui::drawSkyline(forward, v.skyline.result, v.forward_principal_point_px);
  }
  return ui::renderOperatorView(down, forward, hudOf(v.status));
}

int runDaemon(const RunArgs& a) {
  runtime::SettingsLoader loader;
  runtime::Settings settings;
  try {
    if (!a.from_bundle.empty()) {
      const std::string flight_yaml = a.from_bundle + "/flight.yaml";
      if (std::filesystem::exists(flight_yaml)) loader.addFile(flight_yaml);
    }
    if (!a.config.empty()) loader.addFile(a.config);
    if (!a.from_bundle.empty()) {
      // --from-bundle: both cameras play the bundle's videos (a missing forward video: no forward
      // camera), and its NMEA log is the one gps.source: nmea_log plays.
      const std::string b = a.from_bundle;
      loader.addOverride("gps.nmea_log=" + b + "/gps.nmea");
      loader.addOverride("capture.down.source=file");
      loader.addOverride("capture.down.video=" + b + "/down.mkv");
      loader.addOverride("capture.down.frames_csv=" + b + "/down.csv");
      const bool fwd = std::filesystem::exists(b + "/forward.mkv");
      loader.addOverride(std::string("capture.forward.source=") + (fwd ? "file" : "none"));
      if (fwd) {
        loader.addOverride("capture.forward.video=" + b + "/forward.mkv");
        loader.addOverride("capture.forward.frames_csv=" + b + "/forward.csv");
      }
    }
    for (const auto& s : a.sets) loader.addOverride(s);
    if (!a.socket.empty()) loader.addOverride("control.socket=" + a.socket);
    settings = loader.load();
    if (settings.gps_source == gpsd::GpsSourceKind::nmea_log && settings.gps_nmea_log.empty()) {
      throw runtime::ConfigError("gps.nmea_log: required with gps.source: nmea_log (or use --from-bundle)");
    }
    (void)runtime::mavlinkConfig(settings);  // keys that need each other, before anything opens
  } catch (const runtime::ConfigError& e) {
    spdlog::error("{}", e.what());
    return kExitUsage;
  }
  useDaemonLog(a.log_file.empty() ? settings.live.log_file : a.log_file);
  for (const auto& w : loader.warnings()) spdlog::warn("{}", w);

  // SIGINT/SIGTERM are taken by this thread alone (sigtimedwait below); every other thread
  // inherits the mask, so a signal never lands in the middle of a D/A write.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGHUP);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  // A peer that went away (gpsd, a ctl client) is an error return, not the end of the daemon.
  std::signal(SIGPIPE, SIG_IGN);

  // The operator window is opened before the D/A is (so a failure to open it never happens with
  // the outputs live) and only where a display can show it: Qt aborts the process on one it
  // cannot use. Without one, the daemon runs headless, as the operator can still drive it by ctl.
  // After the signal mask: Qt's own threads must not take SIGINT either.
  std::unique_ptr<ui::OperatorWindow> window;
  bool headless = a.headless;
  if (!headless) {
    const std::string problem = ui::displayProblem();
    if (problem.empty()) {
      try {
        window = std::make_unique<ui::OperatorWindow>("monoalt operator view");
      } catch (const std::exception& e) {
        spdlog::warn("no operator view: {}; running headless (as --headless)", e.what());
      }
    } else {
      spdlog::warn("no operator view: {}; running headless (as --headless)", problem);
    }
    headless = window == nullptr;
  }

  runtime::DaemonOptions options;
  options.settings = settings;
  options.record_dir = runtime::expandRecordDir(
      a.record, std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count());
  options.flight_yaml_text = cameraYaml("down", settings.down) + cameraYaml("forward", settings.forward);
  options.keep_view_frames = !headless;
  runtime::Daemon daemon(options);
  try {
    daemon.start();
  } catch (const runtime::ConfigError& e) {  // e.g. a calibration table that cannot be read
    spdlog::error("{}", e.what());
    daemon.stop();
    return kExitUsage;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    daemon.stop();
    return kExitFailure;
  }
  spdlog::info("started in MANUAL; switch with 'monoalt ctl auto'{}", headless ? "" : " or key 'a' in the view");
  int exit_code = 0;
  for (;;) {
    const timespec wait{0, window ? 1'000'000 : 100'000'000};
    const int sig = sigtimedwait(&signals, nullptr, &wait);
    if (sig > 0) {
      spdlog::info("{}: stopping", strsignal(sig));
      break;
    }
    const std::string fatal = daemon.fatalError();
    if (!fatal.empty()) {
      spdlog::critical("fatal: {}; stopping", fatal);
      exit_code = kExitFailure;
      break;
    }
    if (window) {
      const int key = window->show(renderView(daemon.view()), 30);
      if (key == 'a' || key == 'A') daemon.requestMode(control::Mode::automatic);
      if (key == 'm' || key == 'M' || key == ' ') daemon.requestMode(control::Mode::manual);
      if (key == 'q' || key == 27) break;
    }
  }
  daemon.stop();
  return exit_code;
}

}  // namespace

void addRun(CLI::App& app, Commands& commands) {
  auto args = std::make_shared<RunArgs>();
  CLI::App* sub = app.add_subcommand("run", "The live daemon: capture, altitude, skyline, control, D/A");
  sub->add_option("--config", args->config, "YAML config (e.g. config/field.yaml)");
  sub->add_option("--from-bundle", args->from_bundle,
                  "Play a flight bundle's videos in real time as the cameras (no capture cards needed); "
                  "with --set gps.source=nmea_log its NMEA log as the GPS (no gpsd needed)");
  sub->add_option("--record", args->record, "Record the session as a flight bundle in this new directory; {utc} in it becomes the start "
                  "time, e.g. /var/lib/monoalt/flights/{utc} -> .../20260528T100203Z");
  sub->add_option("--set", args->sets, "KEY=VALUE override, e.g. --set dac.kind=csv")->take_all()->allow_extra_args(false);
  sub->add_option("--socket", args->socket, "Control socket (overrides control.socket)");
  sub->add_option("--log-file", args->log_file, "Rotating log file (overrides log.file)");
  sub->add_flag("--headless", args->headless,
                "No operator window (without it, a machine with no usable display runs headless with a warning)");
  sub->footer(kExitCodesHelp);
  sub->callback([args, &commands] { commands.run = [args] { return runDaemon(*args); }; });
}

}  // namespace monoalt::cli

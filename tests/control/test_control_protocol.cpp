// The control socket's protocol on its own: every malformed request gets an error reply
// that says what was expected, and only well-formed ones reach the daemon.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "daemon/control/control_protocol.hpp"
#include "daemon/service/status_report.hpp"

namespace ostd::control {
namespace {

using nlohmann::json;

class RecordingHandler : public ControlHandler {
 public:
  json status() override { return called("status"); }
  json set_brightness(double value) override {
    last_value = value;
    return called("set_brightness");
  }
  json step_brightness(int steps) override {
    last_steps = steps;
    return called("step_brightness");
  }
  json reload() override { return called("reload"); }
  json recalibrate(const std::string& action) override {
    last_action = action;
    return called("recalibrate");
  }
  json set_trainee(const std::string& name) override {
    last_action = name;
    return called("set_trainee");
  }

  std::string last_call;
  std::string last_action;
  double last_value = -1;
  int last_steps = 0;

 private:
  json called(const std::string& what) {
    last_call = what;
    return {{"ok", true}};
  }
};

json ask(const std::string& line, RecordingHandler& h) {
  const std::string reply = handle_request_line(line, h);
  EXPECT_EQ(reply.back(), '\n');
  return json::parse(reply);
}

TEST(ControlProtocol, DispatchesEachWellFormedRequest) {
  RecordingHandler h;
  EXPECT_TRUE(ask(R"({"cmd":"status"})", h)["ok"]);
  EXPECT_EQ(h.last_call, "status");
  ask(R"({"cmd":"reload"})", h);
  EXPECT_EQ(h.last_call, "reload");
  ask(R"({"cmd":"recalibrate"})", h);
  EXPECT_EQ(h.last_call, "recalibrate");
  EXPECT_EQ(h.last_action, "start") << "no action is a start";
  for (const char* action : {"confirm", "cancel", "start"}) {
    ask(std::string(R"({"cmd":"recalibrate","action":")") + action + "\"}", h);
    EXPECT_EQ(h.last_action, action);
  }
  ask(R"({"cmd":"brightness","value":0.25})", h);
  EXPECT_EQ(h.last_call, "set_brightness");
  EXPECT_DOUBLE_EQ(h.last_value, 0.25);
  ask(R"({"cmd":"brightness","step":-1})", h);
  EXPECT_EQ(h.last_call, "step_brightness");
  EXPECT_EQ(h.last_steps, -1);
  ask(R"({"cmd":"trainee","name":"Ida Nørgaard, group B"})", h);
  EXPECT_EQ(h.last_call, "set_trainee");
  EXPECT_EQ(h.last_action, "Ida Nørgaard, group B");
}

TEST(ControlProtocol, RefusesMalformedRequestsWithAReason) {
  const std::pair<std::string, const char*> cases[] = {
      {"not json at all", "not JSON"},
      {"[1,2]", "expected a JSON object"},
      {R"({"command":"status"})", "missing \"cmd\""},
      {R"({"cmd":42})", "missing \"cmd\""},
      {R"({"cmd":"reboot"})", "unknown cmd \"reboot\""},
      {R"({"cmd":"recalibrate","action":"finish"})",
       "\"action\" must be \"start\", \"confirm\" or \"cancel\", got \"finish\""},
      {R"({"cmd":"recalibrate","action":2})", "\"action\" must be"},
      {R"({"cmd":"brightness"})", "exactly one of"},
      {R"({"cmd":"brightness","value":0.5,"step":1})", "exactly one of"},
      {R"({"cmd":"brightness","value":1.5})", "from 0 to 1, got 1.5"},
      {R"({"cmd":"brightness","value":-0.1})", "from 0 to 1"},
      {R"({"cmd":"brightness","value":"bright"})", "must be a number"},
      {R"({"cmd":"brightness","step":3})", "must be 1 or -1, got 3"},
      {R"({"cmd":"trainee"})", "expected \"name\""},
      {R"({"cmd":"trainee","name":7})", "expected \"name\""},
      {R"({"cmd":"trainee","name":""})", "1 to 64 printable characters, got \"\""},
      {R"({"cmd":"trainee","name":"a\nb"})", "printable characters"},
      {"{\"cmd\":\"trainee\",\"name\":\"" + std::string(65, 'x') + "\"}",
       "1 to 64 printable characters"},
      {"{\"cmd\":\"\xff\xfe\"}", "not JSON"},  // not UTF-8
  };
  for (const auto& [request, expected] : cases) {
    RecordingHandler h;
    const json reply = ask(request, h);
    EXPECT_FALSE(reply["ok"]) << request;
    EXPECT_NE(reply["error"].get<std::string>().find(expected), std::string::npos)
        << request << " → " << reply.dump();
    EXPECT_EQ(h.last_call, "") << request << " reached the daemon";
  }
}

TEST(StatusReport, ReadsTheFrameLoopsStatusLine) {
  const auto r = service::parse_status_line(
      "ostd: 29.9 fps | low confidence 12/30 (low confidence 12, rejected 0) | latency p50 "
      "8.4 ms p99 12.1 ms | detect 0.36 pose 0.05 filter 0.00 render 3.53 present 0.99 ms | "
      "dropped 3");
  ASSERT_TRUE(r);
  EXPECT_DOUBLE_EQ(r->fps, 29.9);
  EXPECT_EQ(r->tracking_state, "low confidence");
  EXPECT_EQ(r->tracked, 12u);
  EXPECT_EQ(r->frames, 30u);
  EXPECT_DOUBLE_EQ(r->latency_p50_ms, 8.4);
  EXPECT_DOUBLE_EQ(r->latency_p99_ms, 12.1);
  EXPECT_EQ(r->dropped, 3u);
  EXPECT_FALSE(service::parse_status_line("ostd: config config/ostd.toml | source sim:"));
  EXPECT_FALSE(service::parse_status_line("ostd: stopped after 300 frames in 10 s"));
}

}  // namespace
}  // namespace ostd::control

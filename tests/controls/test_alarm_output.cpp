// The buzzer's output on the host, which has no GPIO chip of its own: no line configured
// is no buzzer and no message; a line that is not there is named in the journal and the
// alarm stays on the display. Driving a real line (gpio-sim) is test_vm_alarm's.
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "daemon/common/error.hpp"
#include "daemon/controls/alarm_output.hpp"

namespace ostd::controls {
namespace {

TEST(AlarmOutput, NoLineIsNoBuzzerAndNoMessage) {
  std::ostringstream log;
  EXPECT_EQ(open_alarm_output(config::AlarmConfig{}, log), nullptr);
  EXPECT_EQ(log.str(), "");
  EXPECT_THROW(AlarmOutput(config::AlarmConfig{}), Error) << "the constructor wants a line";
}

TEST(AlarmOutput, ALineThatIsNotThereIsNamedAndTheDaemonGoesOn) {
  std::ostringstream log;
  config::AlarmConfig config;
  config.line = "OSTD_NO_SUCH_BUZZER";
  EXPECT_EQ(open_alarm_output(config, log), nullptr);
  const std::string text = log.str();
  EXPECT_EQ(text.rfind("ostd: alarm.line: no GPIO line named \"OSTD_NO_SUCH_BUZZER\" on ", 0), 0u)
      << text;
  EXPECT_NE(text.find("; the nerve alarm is on the display only\n"), std::string::npos) << text;

  config.line = "ostd-no-such-chip:3";
  try {
    AlarmOutput output(config);
    FAIL() << "a line on a chip that is not there was had";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(
                  "alarm.line: \"ostd-no-such-chip:3\": no GPIO chip named or labelled "
                  "\"ostd-no-such-chip\"",
                  0),
              0u)
        << e.what();
  }
}

}  // namespace
}  // namespace ostd::controls

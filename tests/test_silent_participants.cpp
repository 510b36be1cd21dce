// SilentParticipants: which participants the daemon warns about, and only once.
#include "daemon/silent_participants.hpp"

#include <gtest/gtest.h>

using frame::daemon::SilentParticipants;

TEST(SilentParticipants, ASilentParticipantIsReportedOnceAfterTheDelay) {
  SilentParticipants s(30.0);
  s.appeared("a", 100.0);
  s.appeared("a", 110.0);  // a repeated report keeps the first time
  EXPECT_TRUE(s.due(129.0).empty());
  const auto d = s.due(131.0);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].participant, "a");
  EXPECT_DOUBLE_EQ(d[0].silent_s, 31.0);
  EXPECT_TRUE(s.due(200.0).empty()) << "reported twice";
}

TEST(SilentParticipants, AParticipantThatSpeaksIsNeverReported) {
  SilentParticipants s(30.0);
  s.appeared("peer", 0.0);
  s.appeared("tool", 0.0);
  s.heard("peer");
  s.heard("");  // a sample whose writer the transport could not tell: ignored
  const auto d = s.due(60.0);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].participant, "tool");
  // Heard before DDS reported it (samples can arrive first) and after: not silent.
  s.heard("early");
  s.appeared("early", 61.0);
  s.heard("early");
  EXPECT_TRUE(s.due(200.0).empty());
  EXPECT_EQ(s.tracked(), 1u);  // only the reported tool
}

TEST(SilentParticipants, ALeftParticipantIsForgottenAndStartsOverWhenItReturns) {
  SilentParticipants s(30.0);
  s.appeared("a", 0.0);
  ASSERT_EQ(s.due(31.0).size(), 1u);
  s.left("a");
  EXPECT_EQ(s.tracked(), 0u);
  s.appeared("a", 40.0);
  EXPECT_TRUE(s.due(60.0).empty());
  ASSERT_EQ(s.due(71.0).size(), 1u);
  // One that spoke, left and came back silent is reported again.
  s.heard("b");
  s.left("b");
  s.appeared("b", 100.0);
  ASSERT_EQ(s.due(131.0).size(), 1u);
}

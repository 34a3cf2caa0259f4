// OSC through liblo's deserialiser and papilio's address map (docs/show-control.md, "OSC address
// map"): each message is built and serialised by liblo itself, as a sender's liblo would, and
// every refusal is counted by kind.
#include <gtest/gtest.h>
#include <lo/lo.h>

#include <cmath>
#include <cstdlib>
#include <vector>

#include "papilio/show/osc_liblo.hpp"

namespace {

using namespace papilio::show;

constexpr std::uint32_t kQlab = 0x0a000007;

// `path` with the arguments `build` adds, as bytes on the wire (OSC 1.0).
template <class Build>
std::vector<std::uint8_t> message(const char* path, Build build) {
  lo_message m = lo_message_new();
  build(m);
  std::size_t size = 0;
  void* data = lo_message_serialise(m, path, nullptr, &size);
  std::vector<std::uint8_t> out(static_cast<std::uint8_t*>(data), static_cast<std::uint8_t*>(data) + size);
  std::free(data);
  lo_message_free(m);
  return out;
}
std::vector<std::uint8_t> bare(const char* path) {
  return message(path, [](lo_message) {});
}

struct Osc {
  ShowInputs in{Patch{}, Patch{}};
  std::vector<std::uint32_t> allow;
  void send(std::vector<std::uint8_t> bytes, std::uint32_t from = kQlab) { osc::dispatch(in, bytes, from, allow); }
  std::uint64_t errors(OscError e) const { return in.counters().osc_errors[static_cast<std::size_t>(e)]; }
};

TEST(OscAddressMap, CuesTakeNoArguments) {
  Osc o;
  o.send(bare("/papilio/wake"));
  EXPECT_EQ(o.in.state().cue, Cue::wake);
  o.send(bare("/papilio/rest"));
  EXPECT_EQ(o.in.state().cue, Cue::rest);
  o.send(bare("/papilio/flee"));
  o.send(bare("/papilio/stop"));
  EXPECT_EQ(o.in.state().cue, Cue::stop);
  EXPECT_EQ(o.in.state().cue_serial, 4u);
  // The same cue twice is two cues: each OSC message is one press of GO.
  o.send(bare("/papilio/stop"));
  EXPECT_EQ(o.in.state().cue_serial, 5u);
  o.send(message("/papilio/wake", [](lo_message m) { lo_message_add_int32(m, 1); }));
  EXPECT_EQ(o.errors(OscError::wrong_types), 1u);
  EXPECT_EQ(o.in.state().cue_serial, 5u);
  EXPECT_EQ(o.in.counters().osc_messages, 5u);
}

TEST(OscAddressMap, FadersTakeOneNumberOfAnyWidthInRange) {
  Osc o;
  o.send(message("/papilio/speed", [](lo_message m) { lo_message_add_float(m, 0.25f); }));
  EXPECT_DOUBLE_EQ(*o.in.state().levels.speed, 0.25);
  o.send(message("/papilio/speed", [](lo_message m) { lo_message_add_int32(m, 1); }));
  EXPECT_DOUBLE_EQ(*o.in.state().levels.speed, 1.0);
  o.send(message("/papilio/tempo", [](lo_message m) { lo_message_add_double(m, 1.5); }));
  EXPECT_DOUBLE_EQ(*o.in.state().levels.tempo, 1.5);
  o.send(bare("/papilio/tempo/auto"));
  EXPECT_FALSE(o.in.state().levels.tempo.has_value());
  o.send(message("/papilio/keypoint", [](lo_message m) { lo_message_add_int32(m, 3); }));
  EXPECT_EQ(o.in.state().cue, Cue::path);
  EXPECT_EQ(o.in.state().cue_arg, 3);
  // Wrong types: a string, two numbers, none; out of range: past the bounds, NaN, a fraction of a keypoint.
  o.send(message("/papilio/speed", [](lo_message m) { lo_message_add_string(m, "fast"); }));
  o.send(message("/papilio/speed", [](lo_message m) {
    lo_message_add_float(m, 0.1f);
    lo_message_add_float(m, 0.2f);
  }));
  o.send(bare("/papilio/speed"));
  EXPECT_EQ(o.errors(OscError::wrong_types), 3u);
  o.send(message("/papilio/speed", [](lo_message m) { lo_message_add_float(m, 1.5f); }));
  o.send(message("/papilio/tempo", [](lo_message m) { lo_message_add_float(m, std::nanf("")); }));
  o.send(message("/papilio/keypoint", [](lo_message m) { lo_message_add_float(m, 2.5f); }));
  o.send(message("/papilio/keypoint", [](lo_message m) { lo_message_add_int32(m, 100); }));
  EXPECT_EQ(o.errors(OscError::out_of_range), 4u);
  EXPECT_DOUBLE_EQ(*o.in.state().levels.speed, 1.0);  // unchanged by any refused message
}

TEST(OscAddressMap, TheEstopLatchesOnceAndAResetIsNeverRemote) {
  Osc o;
  o.send(bare("/papilio/estop"));
  EXPECT_EQ(o.in.state().estop_serial, 1u);
  o.send(message("/papilio/estop", [](lo_message m) { lo_message_add_int32(m, 1); }));  // any form
  EXPECT_EQ(o.in.state().estop_serial, 2u);
  o.send(bare("/papilio/reset"));
  EXPECT_EQ(o.errors(OscError::remote_reset), 1u);
  o.send(bare("/papilio/fly"));
  EXPECT_EQ(o.errors(OscError::unknown_address), 1u);
}

TEST(OscDecode, MalformedPacketsAndBundlesAreCountedNotCrashes) {
  Osc o;
  std::vector<std::uint8_t> m = message("/papilio/speed", [](lo_message x) { lo_message_add_float(x, 0.5f); });
  o.send(std::vector<std::uint8_t>(m.begin(), m.end() - 2));  // the float cut short
  o.send({'/', 'p', 0});                                      // an address not padded to 4 bytes
  o.send({});
  std::vector<std::uint8_t> bad_tag = m;
  bad_tag[16] = 'x';  // ",f" -> "xf": no type tag string (OSC 1.0 requires the comma)
  o.send(bad_tag);
  EXPECT_EQ(o.errors(OscError::malformed), 4u);
  EXPECT_EQ(o.in.counters().malformed, 4u);
}

// A bundle's bytes, as liblo serialises it (OSC 1.0: "#bundle", the time tag, sized elements).
std::vector<std::uint8_t> bundle_of(lo_bundle b) {
  std::size_t size = 0;
  void* data = lo_bundle_serialise(b, nullptr, &size);
  std::vector<std::uint8_t> out(static_cast<std::uint8_t*>(data), static_cast<std::uint8_t*>(data) + size);
  std::free(data);
  lo_bundle_free_recursive(b);
  return out;
}

TEST(OscBundles, EachMessageActsInOrderCheckedAsOneAlone) {
  Osc o;
  lo_bundle b = lo_bundle_new(LO_TT_IMMEDIATE);
  lo_bundle_add_message(b, "/papilio/wake", lo_message_new());
  lo_message speed = lo_message_new();
  lo_message_add_float(speed, 0.25f);
  lo_bundle_add_message(b, "/papilio/speed", speed);
  lo_message wrong = lo_message_new();
  lo_message_add_string(wrong, "fast");
  lo_bundle_add_message(b, "/papilio/tempo", wrong);  // its own refusal; the others still act
  lo_bundle inner = lo_bundle_new(LO_TT_IMMEDIATE);
  lo_bundle_add_message(inner, "/papilio/rest", lo_message_new());
  lo_bundle_add_bundle(b, inner);
  o.send(bundle_of(b));
  EXPECT_EQ(o.in.counters().osc_messages, 3u);
  EXPECT_EQ(o.errors(OscError::wrong_types), 1u);
  EXPECT_EQ(o.in.state().cue_serial, 2u);
  EXPECT_EQ(o.in.state().cue, Cue::rest);  // the nested bundle's message, after the wake
  ASSERT_TRUE(o.in.state().levels.speed.has_value());
  EXPECT_DOUBLE_EQ(*o.in.state().levels.speed, 0.25);
  EXPECT_EQ(o.in.counters().received, 4u);  // each message counted as one
}

TEST(OscBundles, ABrokenBundleIsRefusedWholeBeforeAnyOfItActs) {
  Osc o;
  lo_bundle b = lo_bundle_new(LO_TT_IMMEDIATE);
  lo_bundle_add_message(b, "/papilio/wake", lo_message_new());
  lo_bundle_add_message(b, "/papilio/estop", lo_message_new());
  std::vector<std::uint8_t> bytes = bundle_of(b);
  // The second element's size past the datagram's end.
  std::vector<std::uint8_t> cut(bytes.begin(), bytes.end() - 4);
  o.send(cut);
  // A size that is not a multiple of 4.
  std::vector<std::uint8_t> odd = bytes;
  odd[19] = static_cast<std::uint8_t>(odd[19] + 1);
  o.send(odd);
  o.send(std::vector<std::uint8_t>(bytes.begin(), bytes.begin() + 12));  // no whole time tag
  o.send(std::vector<std::uint8_t>(bytes.begin(), bytes.begin() + 16));  // no element at all
  EXPECT_EQ(o.errors(OscError::malformed), 4u);
  EXPECT_EQ(o.in.state().cue_serial, 0u);
  EXPECT_EQ(o.in.state().estop_serial, 0u) << "nothing of a refused bundle acts";
  // Past the bounds: 65 messages, or bundles nested five deep.
  lo_bundle many = lo_bundle_new(LO_TT_IMMEDIATE);
  for (int i = 0; i < 65; ++i) lo_bundle_add_message(many, "/papilio/wake", lo_message_new());
  o.send(bundle_of(many));
  lo_bundle deep = lo_bundle_new(LO_TT_IMMEDIATE);
  lo_bundle at = deep;
  for (int i = 0; i < 4; ++i) {
    lo_bundle next = lo_bundle_new(LO_TT_IMMEDIATE);
    lo_bundle_add_bundle(at, next);
    at = next;
  }
  lo_bundle_add_message(at, "/papilio/wake", lo_message_new());
  o.send(bundle_of(deep));
  EXPECT_EQ(o.errors(OscError::bundle), 2u);
  EXPECT_EQ(o.in.state().cue_serial, 0u);
  // The whole bundle, as sent: both act.
  o.send(bytes);
  EXPECT_EQ(o.in.state().cue_serial, 1u);
  EXPECT_EQ(o.in.state().estop_serial, 1u);
}

TEST(OscAddressMap, TheAllowListIsHeld) {
  Osc o;
  o.allow = {kQlab};
  o.send(bare("/papilio/wake"), kQlab + 1);
  EXPECT_EQ(o.in.counters().not_allowed, 1u);
  EXPECT_EQ(o.in.state().cue_serial, 0u);
  o.send(bare("/papilio/wake"), kQlab);
  EXPECT_EQ(o.in.state().cue_serial, 1u);
}

}  // namespace

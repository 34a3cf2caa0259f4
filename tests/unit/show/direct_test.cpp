// The direct personality (docs/show-control.md, "Channel map: the direct personality"), E1.31
// universe synchronisation as ShowInputs keeps it (ANSI E1.31-2018 sections 6.2.4, 6.2.6, 6.3.3,
// 11.1 and 11.2) and Art-Net 4's ArtSync, and the data and sync packets papilio sends as the conductor, byte for byte
// against tables 4-1 and 4-2.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>

#include "../../support/show_packets.hpp"
#include "papilio/show/direct_personality.hpp"
#include "papilio/show/e131.hpp"
#include "papilio/show/show_inputs.hpp"

namespace {

using namespace papilio::show;
using papilio::testing::artnet_dmx;
using papilio::testing::artnet_sync;
using papilio::testing::Bytes;
using papilio::testing::e131_data;
using papilio::testing::e131_sync;
using papilio::testing::E131Data;

constexpr std::uint32_t kConductor = 0x0a00000a;  // 10.0.0.10

// ---- The channel map ----

TEST(DirectPersonality, EachJointIsCoarseThenFineFromTheStartAddress) {
  Bytes slots(512, 0);
  // Joint 0 at slots 20 (coarse) and 21 (fine), joint 1 at 22 and 23, counted from 1.
  slots[19] = 0x12;
  slots[20] = 0x34;
  slots[21] = 0xff;
  slots[22] = 0xfe;
  const DirectLevels d = decode_direct(slots, 20, 3);
  EXPECT_EQ(d.joints, 3);
  EXPECT_EQ(d.value[0], 0x1234);
  EXPECT_EQ(d.value[1], 0xfffe);
  EXPECT_EQ(d.value[2], 0);
  // A universe cut short reads 0 past its end, as DMX512 receivers treat a short packet.
  const Bytes short_universe{0x80, 0x00, 0x40};
  const DirectLevels s = decode_direct(short_universe, 1, 2);
  EXPECT_EQ(s.value[0], 0x8000);
  EXPECT_EQ(s.value[1], 0x4000);
}

TEST(DirectPersonality, ValuesMapOntoTheJointsOwnTravel) {
  // A joint of travel -70 .. 90 degrees: 32768 is its centre, 10 degrees; 65535 its max; 1 and 0 its min.
  EXPECT_DOUBLE_EQ(direct_degrees(32768, -70, 90), 10.0);
  EXPECT_DOUBLE_EQ(direct_degrees(65535, -70, 90), 90.0);
  EXPECT_DOUBLE_EQ(direct_degrees(1, -70, 90), -70.0);
  EXPECT_DOUBLE_EQ(direct_degrees(0, -70, 90), -70.0);
  EXPECT_EQ(direct_value(10.0, -70, 90), kDirectCentre);
  EXPECT_EQ(direct_value(90.0, -70, 90), 65535);
  EXPECT_EQ(direct_value(-70.0, -70, 90), 1);
  // Outside the travel, held to its end; not a number, the centre.
  EXPECT_EQ(direct_value(400.0, -70, 90), 65535);
  EXPECT_EQ(direct_value(-400.0, -70, 90), 1);
  EXPECT_EQ(direct_value(std::nan(""), -70, 90), kDirectCentre);
  // The round trip is within one step of 160 / 65534 degrees.
  for (double deg = -70.0; deg <= 90.0; deg += 0.37)
    EXPECT_NEAR(direct_degrees(direct_value(deg, -70, 90), -70, 90), deg, 0.5 * 160.0 / 65534 + 1e-9) << deg;
}

TEST(DirectPersonality, EncodeIsDecodesInverse) {
  const std::uint16_t values[] = {1, 32768, 65535, 0x0102, 0xfe01};
  Bytes slots(512, 0);
  encode_direct(slots, 503, values);  // the last joint ends at slot 512
  const DirectLevels d = decode_direct(slots, 503, 5);
  for (int j = 0; j < 5; ++j) EXPECT_EQ(d.value[static_cast<std::size_t>(j)], values[j]);
  // Past the universe nothing is written.
  Bytes tiny(3, 0);
  encode_direct(tiny, 2, std::span(values, 2));
  EXPECT_EQ(tiny, (Bytes{0, 0x00, 0x01}));
}

// ---- ShowInputs with a direct patch ----

Patch direct_patch(int joints, OnLoss on_loss = OnLoss::hold) {
  Patch p;
  p.enabled = true;
  p.universe = 1;
  p.address = 1;
  p.personality = Personality::direct;
  p.joints = joints;
  p.on_loss = on_loss;
  return p;
}

Bytes frame(std::uint8_t sequence, std::uint16_t value, std::uint16_t sync_address = 0, std::uint8_t options = 0,
            std::uint8_t cid = 0xc1) {
  E131Data d;
  d.universe = 1;
  d.sequence = sequence;
  d.sync_address = sync_address;
  d.options = options;
  d.cid_byte = cid;
  d.slots = Bytes(4, 0);
  const std::uint16_t v[] = {value, static_cast<std::uint16_t>(65535 - value)};
  encode_direct(d.slots, 1, v);
  return e131_data(d);
}

TEST(ShowInputsDirect, EachFrameIsTheJointsNewestWithItsSequenceAndArrival) {
  ShowInputs in(direct_patch(2), Patch{});
  in.on_e131(frame(7, 1000), kConductor, 1.0);
  EXPECT_TRUE(in.direct().held);
  EXPECT_EQ(in.direct().serial, 1u);
  EXPECT_EQ(in.direct().sequence, 7);
  EXPECT_DOUBLE_EQ(in.direct().arrival_s, 1.0);
  EXPECT_EQ(in.direct().levels.value[0], 1000);
  EXPECT_EQ(in.direct().levels.value[1], 64535);
  // The control personality's state is not touched: no cue comes of joint slots.
  EXPECT_EQ(in.state().cue_serial, 0u);
  // A duplicate (section 6.7.2) is dropped: the joints keep the frame they had.
  in.on_e131(frame(7, 2000), kConductor, 1.01);
  EXPECT_EQ(in.direct().serial, 1u);
  in.on_e131(frame(8, 2000), kConductor, 1.02);
  EXPECT_EQ(in.direct().serial, 2u);
  EXPECT_EQ(in.direct().levels.value[0], 2000);
}

TEST(ShowInputsDirect, ALostSourceIsNewsForTheJointsWithItsOnLoss) {
  ShowInputs in(direct_patch(2, OnLoss::rest), Patch{});
  in.on_e131(frame(1, 1000), kConductor, 0.0);
  in.expire(2.6);  // E131_NETWORK_DATA_LOSS_TIMEOUT, 2.5 s (section 6.7.1)
  EXPECT_FALSE(in.direct().held);
  EXPECT_EQ(in.direct().loss_serial, 1u);
  EXPECT_EQ(in.direct().on_loss, OnLoss::rest);
  // Stream_Terminated (section 6.2.6, options bit 6) is a loss at once.
  in.on_e131(frame(2, 1000), kConductor, 3.0);
  in.on_e131(frame(3, 1000, 0, 0x40), kConductor, 3.01);
  EXPECT_FALSE(in.direct().held);
  EXPECT_EQ(in.direct().loss_serial, 2u);
}

// ---- Universe synchronisation (section 11) ----

TEST(ShowInputsSync, DataNamingASyncAddressIsActedOnAtOnceUntilTheFirstSyncPacket) {
  // Section 6.2.4.1: "must not attempt to synchronize any data on a Synchronization Address until
  // it has received its first E1.31 Synchronization Packet containing that address" (and 11.1.1).
  ShowInputs in(direct_patch(2), Patch{});
  in.on_e131(frame(1, 100, 9), kConductor, 0.0);
  EXPECT_EQ(in.direct().serial, 1u);
  EXPECT_EQ(in.sync_address(), 9);  // the receiver joins universe 9's group for the sync packets
  EXPECT_EQ(in.counters().held_for_sync, 0u);
}

TEST(ShowInputsSync, OnceSynchronisedDataWaitsForItsSyncPacketAndTheNewestWins) {
  ShowInputs in(direct_patch(2), Patch{});
  in.on_e131(frame(1, 100, 9), kConductor, 0.0);
  in.on_e131(e131_sync(9, 1), kConductor, 0.01);  // the sync stream for address 9 begins
  in.on_e131(frame(2, 200, 9), kConductor, 0.02);
  in.on_e131(frame(3, 300, 9), kConductor, 0.025);
  // Held (section 6.2.4.1: "it shall hold that E1.31 Data Packet until the arrival of the
  // appropriate E1.31 Synchronization Packet").
  EXPECT_EQ(in.direct().serial, 1u);
  EXPECT_EQ(in.direct().levels.value[0], 100);
  EXPECT_EQ(in.counters().held_for_sync, 2u);
  EXPECT_EQ(in.counters().sync_replaced, 1u);  // frame 2, which frame 3 replaced
  EXPECT_EQ(in.direct().replaced, 1u);
  // A sync packet for another address, or for address 0 (section 6.3.3.1: ignored), or from
  // another source, releases nothing.
  in.on_e131(e131_sync(10, 2), kConductor, 0.026);
  in.on_e131(e131_sync(0, 3), kConductor, 0.027);
  EXPECT_EQ(in.direct().serial, 1u);
  // Its sync packet: the newest data acts (section 11.2.1: of several packets before one sync,
  // the last is the universe's), stamped with the sync packet's arrival.
  in.on_e131(e131_sync(9, 4), kConductor, 0.03);
  EXPECT_EQ(in.direct().serial, 2u);
  EXPECT_EQ(in.direct().levels.value[0], 300);
  EXPECT_EQ(in.direct().sequence, 3);
  EXPECT_DOUBLE_EQ(in.direct().arrival_s, 0.03);
  EXPECT_EQ(in.counters().synced, 1u);
  // A second sync packet with nothing waiting changes nothing.
  in.on_e131(e131_sync(9, 5), kConductor, 0.04);
  EXPECT_EQ(in.direct().serial, 2u);
  // A frame still waiting when its source terminates never acts, and is counted with the replaced.
  in.on_e131(frame(4, 400, 9), kConductor, 0.05);
  in.on_e131(frame(5, 400, 9, 0x40), kConductor, 0.06);
  EXPECT_EQ(in.direct().serial, 2u);
  EXPECT_EQ(in.direct().replaced, 2u);
  EXPECT_EQ(in.counters().sync_replaced, 2u);
}

TEST(ShowInputsSync, ASyncPacketFromAnotherSourceReleasesNothing) {
  ShowInputs in(direct_patch(2), Patch{});
  in.on_e131(frame(1, 100, 9), kConductor, 0.0);
  in.on_e131(e131_sync(9, 1), kConductor, 0.01);
  in.on_e131(frame(2, 200, 9), kConductor, 0.02);
  Bytes other = e131_sync(9, 2);
  for (std::size_t i = 22; i < 38; ++i) other[i] = 0x99;  // another CID
  in.on_e131(other, kConductor, 0.03);
  EXPECT_EQ(in.direct().serial, 1u);
}

TEST(ShowInputsSync, UnsynchronisedDataDiscardsWhatWaitsAndActsAtOnce) {
  // Section 6.2.4.1: "If a receiver is presented with an E1.31 Data Packet containing a
  // Synchronization Address of 0, it shall discard any data waiting to be processed and
  // immediately act on that Data Packet."
  ShowInputs in(direct_patch(2), Patch{});
  in.on_e131(frame(1, 100, 9), kConductor, 0.0);
  in.on_e131(e131_sync(9, 1), kConductor, 0.01);
  in.on_e131(frame(2, 200, 9), kConductor, 0.02);
  in.on_e131(frame(3, 300, 0), kConductor, 0.03);
  EXPECT_EQ(in.direct().serial, 2u);
  EXPECT_EQ(in.direct().levels.value[0], 300);
  in.on_e131(e131_sync(9, 2), kConductor, 0.04);  // the discarded frame 2 does not come back
  EXPECT_EQ(in.direct().serial, 2u);
  EXPECT_EQ(in.direct().levels.value[0], 300);
}

TEST(ShowInputsSync, LostSynchronisationHoldsDataUnlessTheSourceForcesIt) {
  // Section 11.1.2: synchronisation stops when no sync packet came for 2.5 s; then the
  // Force_Synchronization bit (section 6.2.6, bit 5) says what to do: 0, hold new data until
  // synchronisation resumes; 1, act on the next data packet without waiting.
  for (const bool force : {false, true}) {
    SCOPED_TRACE(force ? "forced" : "not forced");
    ShowInputs in(direct_patch(2), Patch{});
    const std::uint8_t options = force ? 0x20 : 0x00;
    in.on_e131(frame(1, 100, 9, options), kConductor, 0.0);
    in.on_e131(e131_sync(9, 1), kConductor, 0.01);
    in.on_e131(frame(2, 200, 9, options), kConductor, 0.02);
    in.on_e131(e131_sync(9, 2), kConductor, 0.03);
    EXPECT_EQ(in.direct().serial, 2u);
    // The data goes on at 25 Hz, the sync packets stop; past 2.5 s without one:
    double t = 0.04;
    for (std::uint8_t seq = 3; t < 3.0; ++seq, t += 0.04) in.on_e131(frame(seq, 300, 9, options), kConductor, t);
    in.expire(t);
    if (force) {
      EXPECT_EQ(in.direct().levels.value[0], 300);
      const std::uint32_t before = in.direct().serial;
      in.on_e131(frame(200, 400, 9, options), kConductor, t + 0.04);
      EXPECT_EQ(in.direct().serial, before + 1);  // each packet at once, as unsynchronised data
    } else {
      EXPECT_EQ(in.direct().serial, 2u);
      EXPECT_EQ(in.direct().levels.value[0], 200);
      // Synchronisation resumes: the newest waiting data acts.
      in.on_e131(e131_sync(9, 3), kConductor, t + 0.01);
      EXPECT_EQ(in.direct().serial, 3u);
      EXPECT_EQ(in.direct().levels.value[0], 300);
    }
  }
}

TEST(ShowInputsSync, TheControlPersonalityIsSynchronisedToo) {
  Patch p;
  p.enabled = true;
  p.universe = 1;
  p.address = 1;
  ShowInputs in(p, Patch{});
  E131Data d;
  d.universe = 1;
  d.sync_address = 5;
  d.slots = papilio::testing::control_slots(1, 15);
  in.on_e131(e131_data(d), kConductor, 0.0);
  EXPECT_EQ(in.state().cue_serial, 1u);  // no sync packet yet: at once
  in.on_e131(e131_sync(5, 1), kConductor, 0.01);
  d.sequence = 1;
  d.slots = papilio::testing::control_slots(1, 25);
  in.on_e131(e131_data(d), kConductor, 0.02);
  EXPECT_EQ(in.state().cue, Cue::wake);  // held
  in.on_e131(e131_sync(5, 2), kConductor, 0.03);
  EXPECT_EQ(in.state().cue, Cue::rest);
}

TEST(ShowInputsSync, TheEndOfSynchronisationIsCountedOnceAndIgnoredSyncPacketsToo) {
  // Section 11.1.2: no sync packet for E131_NETWORK_DATA_LOSS_TIMEOUT (2.5 s) and synchronisation
  // is lost: one count, whether a tick or a data packet sees it first, until sync packets return.
  ShowInputs in(direct_patch(2), Patch{});
  in.on_e131(frame(1, 100, 9), kConductor, 0.0);
  in.on_e131(e131_sync(9, 1), kConductor, 0.01);
  in.on_e131(e131_sync(0, 2), kConductor, 0.02);  // address 0: ignored (6.3.3.1)
  Bytes other = e131_sync(9, 3);
  for (std::size_t i = 22; i < 38; ++i) other[i] = 0x99;  // another CID: ignored
  in.on_e131(other, kConductor, 0.03);
  EXPECT_EQ(in.counters().sync, 3u);
  EXPECT_EQ(in.counters().sync_ignored, 2u);
  // The data goes on at 25 Hz (so the source is not lost), the sync packets stop.
  std::uint8_t seq = 2;
  for (double t = 0.04; t < 2.5; t += 0.04) in.on_e131(frame(seq++, 200, 9), kConductor, t);
  in.expire(2.50);  // 2.49 s after the holder's last sync packet: still synchronised
  EXPECT_EQ(in.counters().sync_timeouts, 0u);
  in.expire(2.52);
  in.expire(2.60);
  in.on_e131(frame(seq++, 200, 9), kConductor, 2.61);
  EXPECT_EQ(in.counters().sync_timeouts, 1u);
  // Back, and lost again: a second, seen first by a data packet this time.
  in.on_e131(e131_sync(9, 4), kConductor, 2.62);
  in.on_e131(frame(seq++, 300, 9), kConductor, 4.0);
  EXPECT_EQ(in.counters().sync_timeouts, 1u);
  in.on_e131(frame(seq++, 300, 9), kConductor, 5.2);
  EXPECT_EQ(in.counters().sync_timeouts, 2u);
  in.expire(5.3);
  EXPECT_EQ(in.counters().sync_timeouts, 2u);
  EXPECT_EQ(in.counters().losses, 0u);
  EXPECT_EQ(in.counters().sync, 4u);
}

// ---- ArtSync (Art-Net 4, "ArtSync": "Managing Synchronous and non-Synchronous modes" and
// "Multiple controllers") ----

constexpr std::uint16_t kArtPort = 6454;

Bytes art_frame(std::uint8_t sequence, std::uint16_t value) {
  Bytes slots(4, 0);
  const std::uint16_t v[] = {value, static_cast<std::uint16_t>(65535 - value)};
  encode_direct(slots, 1, v);
  return artnet_dmx(1, slots, sequence);
}

TEST(ShowInputsArtSync, TheArtSyncPacketIsFourteenBytesOfTheSpecification) {
  const Bytes b = artnet_sync();
  ASSERT_EQ(b.size(), 14u);
  const artnet::Packet p = artnet::decode(b);
  ASSERT_TRUE(p.ok()) << artnet::to_string(p.error);
  EXPECT_EQ(p.kind, artnet::Kind::sync);
  EXPECT_EQ(p.opcode, 0x5200);
}

TEST(ShowInputsArtSync, NonSynchronousUntilTheFirstArtSyncThenEachArtDmxWaitsForTheNext) {
  // "At power on or reset a node shall operate in non-synchronous mode. This means that ArtDmx
  // packets will be immediately processed and output."
  ShowInputs in(Patch{}, direct_patch(2));
  in.on_artnet(art_frame(1, 100), kConductor, kArtPort, 0.0);
  EXPECT_EQ(in.direct().serial, 1u);
  EXPECT_EQ(in.direct().levels.value[0], 100);
  // "When a node receives an ArtSync packet it should transfer to synchronous operation. This
  // means that received ArtDmx packets will be buffered and output when the next ArtSync is
  // received."
  in.on_artnet(artnet_sync(), kConductor, kArtPort, 0.01);
  EXPECT_EQ(in.direct().serial, 1u);  // nothing was waiting
  in.on_artnet(art_frame(2, 200), kConductor, kArtPort, 0.02);
  in.on_artnet(art_frame(3, 300), kConductor, kArtPort, 0.025);
  EXPECT_EQ(in.direct().serial, 1u);
  EXPECT_EQ(in.direct().levels.value[0], 100);
  EXPECT_EQ(in.counters().held_for_sync, 2u);
  EXPECT_EQ(in.counters().sync_replaced, 1u);  // frame 2, which frame 3 replaced
  EXPECT_EQ(in.direct().replaced, 1u);
  // The ArtSync: the newest buffered frame goes out, stamped with the ArtSync's arrival.
  in.on_artnet(artnet_sync(), kConductor, kArtPort, 0.03);
  EXPECT_EQ(in.direct().serial, 2u);
  EXPECT_EQ(in.direct().levels.value[0], 300);
  EXPECT_EQ(in.direct().sequence, 3);
  EXPECT_DOUBLE_EQ(in.direct().arrival_s, 0.03);
  EXPECT_EQ(in.counters().sync, 2u);
  EXPECT_EQ(in.counters().synced, 1u);
  EXPECT_EQ(in.counters().sync_ignored, 0u);
  // A second ArtSync with nothing buffered changes nothing.
  in.on_artnet(artnet_sync(), kConductor, kArtPort, 0.04);
  EXPECT_EQ(in.direct().serial, 2u);
  EXPECT_EQ(in.counters().synced, 1u);
}

TEST(ShowInputsArtSync, AnArtSyncFromAnotherAddressThanTheArtDmxIsIgnored) {
  // "a node shall compare the source IP of the ArtSync to the source IP of the most recent ArtDmx
  // packet. The ArtSync shall be ignored if the IP addresses do not match."
  constexpr std::uint32_t kOther = 0x0a00000b;  // 10.0.0.11
  ShowInputs in(Patch{}, direct_patch(2));
  in.on_artnet(artnet_sync(), kConductor, kArtPort, 0.0);  // before any ArtDmx: nothing to match
  in.on_artnet(art_frame(1, 100), kConductor, kArtPort, 0.01);
  in.on_artnet(artnet_sync(), kOther, kArtPort, 0.02);  // not the ArtDmx's sender: still non-synchronous
  in.on_artnet(art_frame(2, 200), kConductor, kArtPort, 0.03);
  EXPECT_EQ(in.direct().serial, 2u);
  EXPECT_EQ(in.counters().sync_ignored, 2u);
  EXPECT_EQ(in.counters().held_for_sync, 0u);
  // The sender's own ArtSync, from another port of the same address, counts: the rule is the IP.
  in.on_artnet(artnet_sync(), kConductor, 49152, 0.04);
  in.on_artnet(art_frame(3, 300), kConductor, kArtPort, 0.05);
  EXPECT_EQ(in.counters().held_for_sync, 1u);
  in.on_artnet(artnet_sync(), kOther, kArtPort, 0.06);  // releases nothing
  EXPECT_EQ(in.direct().serial, 2u);
  in.on_artnet(artnet_sync(), kConductor, kArtPort, 0.07);
  EXPECT_EQ(in.direct().serial, 3u);
  EXPECT_EQ(in.counters().sync_ignored, 3u);
  EXPECT_EQ(in.counters().synced, 1u);
}

TEST(ShowInputsArtSync, FourSecondsWithoutArtSyncIsNonSynchronousAgain) {
  // "a node shall time out to non-synchronous operation if an ArtSync is not received for 4
  // seconds or more": the buffered ArtDmx goes out then, and the next ones at once.
  ShowInputs in(Patch{}, direct_patch(2));
  in.on_artnet(art_frame(1, 100), kConductor, kArtPort, 0.0);
  in.on_artnet(artnet_sync(), kConductor, kArtPort, 0.01);
  // ArtDmx goes on at 25 Hz (the source stays live: no loss), the ArtSync stops.
  double t = 0.02;
  std::uint8_t seq = 2;
  for (; t < 4.0; ++seq, t += 0.04) in.on_artnet(art_frame(seq, 200), kConductor, kArtPort, t);
  in.expire(4.0);  // 3.99 s after the ArtSync: still synchronous
  EXPECT_EQ(in.direct().serial, 1u);
  EXPECT_EQ(in.counters().sync_timeouts, 0u);
  in.expire(4.02);
  EXPECT_EQ(in.counters().sync_timeouts, 1u);
  EXPECT_EQ(in.direct().serial, 2u);  // the buffered frame, output at the time-out
  EXPECT_EQ(in.direct().levels.value[0], 200);
  EXPECT_DOUBLE_EQ(in.direct().arrival_s, 4.02);
  in.on_artnet(art_frame(seq, 300), kConductor, kArtPort, 4.03);
  EXPECT_EQ(in.direct().serial, 3u);  // at once
  EXPECT_EQ(in.direct().levels.value[0], 300);
  in.expire(9.0);
  EXPECT_EQ(in.counters().sync_timeouts, 1u);  // once
  EXPECT_EQ(in.counters().losses, 1u);         // the ArtDmx stopped at 4.03 too: a loss, 2.5 s on
  EXPECT_EQ(in.counters().synced, 0u);
}

TEST(ShowInputsArtSync, ALostSourceDropsItsBufferedFrameAndTheNextStartsNonSynchronous) {
  constexpr std::uint32_t kNext = 0x0a00000b;
  ShowInputs in(Patch{}, direct_patch(2));
  in.on_artnet(art_frame(1, 100), kConductor, kArtPort, 0.0);
  in.on_artnet(artnet_sync(), kConductor, kArtPort, 0.01);
  in.on_artnet(art_frame(2, 200), kConductor, kArtPort, 0.02);  // buffered
  in.expire(2.6);                                               // silent for the loss timeout
  EXPECT_EQ(in.counters().losses, 1u);
  EXPECT_EQ(in.counters().sync_replaced, 1u);
  EXPECT_EQ(in.direct().replaced, 1u);
  EXPECT_EQ(in.direct().serial, 1u);
  in.on_artnet(art_frame(1, 500), kNext, kArtPort, 2.7);  // a new console: output at once
  EXPECT_EQ(in.direct().serial, 2u);
  EXPECT_EQ(in.direct().levels.value[0], 500);
  EXPECT_EQ(in.counters().sync_timeouts, 0u);
}

TEST(ShowInputsArtSync, TheControlPersonalityWaitsForArtSyncToo) {
  Patch p;
  p.enabled = true;
  p.universe = 0;
  p.address = 1;
  ShowInputs in(Patch{}, p);
  in.on_artnet(artnet_dmx(0, papilio::testing::control_slots(1, 15)), kConductor, kArtPort, 0.0);
  EXPECT_EQ(in.state().cue, Cue::wake);
  in.on_artnet(artnet_sync(), kConductor, kArtPort, 0.01);
  in.on_artnet(artnet_dmx(0, papilio::testing::control_slots(1, 25)), kConductor, kArtPort, 0.02);
  EXPECT_EQ(in.state().cue, Cue::wake);  // buffered
  in.on_artnet(artnet_sync(), kConductor, kArtPort, 0.03);
  EXPECT_EQ(in.state().cue, Cue::rest);
  EXPECT_EQ(in.state().cue_serial, 2u);
}

// ---- The packets the conductor sends (tables 4-1 and 4-2) ----

std::uint16_t u16(const std::uint8_t* p) { return static_cast<std::uint16_t>((p[0] << 8) | p[1]); }
std::uint32_t u32(const std::uint8_t* p) { return (std::uint32_t{u16(p)} << 16) | u16(p + 2); }

TEST(E131Encode, AFullDataPacketIsTable41ByteForByte) {
  e131::DataHeader h;
  for (std::size_t i = 0; i < h.cid.size(); ++i) h.cid[i] = static_cast<std::uint8_t>(0xa0 + i);
  h.source_name = "papilio conductor";
  h.priority = 150;
  h.sync_address = 7;
  h.sequence = 201;
  h.universe = 0x1234;
  Bytes slots(512);
  for (std::size_t i = 0; i < slots.size(); ++i) slots[i] = static_cast<std::uint8_t>(i * 7);
  std::array<std::uint8_t, e131::kDataPacketMax> out{};
  ASSERT_EQ(e131::encode_data(out, h, slots), 638u);
  const std::uint8_t* b = out.data();
  EXPECT_EQ(u16(b + 0), 0x0010);  // preamble size (section 5.1)
  EXPECT_EQ(u16(b + 2), 0x0000);  // post-amble size (5.2)
  // ACN packet identifier (5.3): "ASC-E1.17" and three NULs.
  const std::uint8_t id[12] = {0x41, 0x53, 0x43, 0x2d, 0x45, 0x31, 0x2e, 0x31, 0x37, 0x00, 0x00, 0x00};
  EXPECT_EQ(std::memcmp(b + 4, id, 12), 0);
  EXPECT_EQ(u16(b + 16), 0x726e);                                       // root flags 0x7, length 638 - 16 = 622 (5.4)
  EXPECT_EQ(u32(b + 18), 0x00000004u);                                  // VECTOR_ROOT_E131_DATA (5.5)
  for (std::size_t i = 0; i < 16; ++i) EXPECT_EQ(b[22 + i], h.cid[i]);  // CID (5.6)
  EXPECT_EQ(u16(b + 38), 0x7258);                                       // framing flags, length 638 - 38 = 600 (6.2.1)
  EXPECT_EQ(u32(b + 40), 0x00000002u);                                  // VECTOR_E131_DATA_PACKET
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(b + 44)), "papilio conductor");  // 6.2.2, NUL-terminated
  for (std::size_t i = 44 + 17; i < 108; ++i) EXPECT_EQ(b[i], 0) << i;
  EXPECT_EQ(b[108], 150);           // priority (6.2.3)
  EXPECT_EQ(u16(b + 109), 7);       // synchronisation address (6.2.4)
  EXPECT_EQ(b[111], 201);           // sequence number (6.2.5)
  EXPECT_EQ(b[112], 0);             // options (6.2.6)
  EXPECT_EQ(u16(b + 113), 0x1234);  // universe (6.2.7)
  EXPECT_EQ(u16(b + 115), 0x720b);  // DMP flags, length 638 - 115 = 523 (7.1)
  EXPECT_EQ(b[117], 0x02);          // VECTOR_DMP_SET_PROPERTY (7.2)
  EXPECT_EQ(b[118], 0xa1);          // address and data type (7.3)
  EXPECT_EQ(u16(b + 119), 0x0000);  // first property address (7.4)
  EXPECT_EQ(u16(b + 121), 0x0001);  // address increment (7.5)
  EXPECT_EQ(u16(b + 123), 0x0201);  // property value count: 513 (7.6)
  EXPECT_EQ(b[125], 0x00);          // the START code (7.7)
  EXPECT_EQ(std::memcmp(b + 126, slots.data(), 512), 0);
  // And papilio's own decoder takes it whole.
  const e131::Packet p = e131::decode(std::span(out.data(), 638));
  ASSERT_TRUE(p.ok()) << e131::to_string(p.error);
  EXPECT_EQ(p.data.universe, 0x1234);
  EXPECT_EQ(p.data.sequence, 201);
  EXPECT_EQ(p.data.sync_address, 7);
}

TEST(E131Encode, OptionsAndAShortPacket) {
  e131::DataHeader h;
  h.terminated = true;
  h.preview = true;
  h.force_sync = true;
  h.source_name = std::string_view("a name longer than sixty-three bytes, which E1.31 cuts to fit with its NUL");
  const Bytes slots{1, 2, 3, 4};
  std::array<std::uint8_t, e131::kDataPacketMax> out{};
  ASSERT_EQ(e131::encode_data(out, h, slots), 130u);
  EXPECT_EQ(out[112], 0x80 | 0x40 | 0x20);  // bits 7, 6 and 5 (6.2.6)
  EXPECT_EQ(out[44 + 63], 0);               // the name's NUL is within its 64 bytes
  EXPECT_EQ(u16(out.data() + 16), 0x7000 | (130 - 16));
  EXPECT_EQ(u16(out.data() + 123), 5);
  const e131::Packet p = e131::decode(std::span(out.data(), 130));
  ASSERT_TRUE(p.ok()) << e131::to_string(p.error);
  EXPECT_TRUE(p.data.terminated);
  EXPECT_EQ(p.data.slots.size(), 4u);
}

TEST(E131Encode, ASyncPacketIsTable42ByteForByte) {
  e131::Cid cid{};
  cid.fill(0x5a);
  std::array<std::uint8_t, e131::kSyncPacketSize> out{};
  out.fill(0xee);
  ASSERT_EQ(e131::encode_sync(out, cid, 77, 63999), 49u);
  const std::uint8_t* b = out.data();
  EXPECT_EQ(u16(b + 0), 0x0010);
  EXPECT_EQ(u16(b + 16), 0x7021);       // root length 49 - 16 = 33
  EXPECT_EQ(u32(b + 18), 0x00000008u);  // VECTOR_ROOT_E131_EXTENDED
  EXPECT_EQ(u16(b + 38), 0x700b);       // framing length 49 - 38 = 11 (6.3.1)
  EXPECT_EQ(u32(b + 40), 0x00000001u);  // VECTOR_E131_EXTENDED_SYNCHRONIZATION
  EXPECT_EQ(b[44], 77);                 // sequence number (6.3.2)
  EXPECT_EQ(u16(b + 45), 63999);        // synchronisation address (6.3.3)
  EXPECT_EQ(u16(b + 47), 0);            // reserved (6.3.4)
  const e131::Packet p = e131::decode(out);
  ASSERT_TRUE(p.ok()) << e131::to_string(p.error);
  EXPECT_EQ(p.kind, e131::Kind::sync);
  EXPECT_EQ(p.sync.sync_address, 63999);
  EXPECT_EQ(p.sync.sequence, 77);
}

TEST(E131Encode, ADiscoveryPacketIsTable43ByteForByte) {
  e131::Cid cid{};
  cid.fill(0x77);
  const std::uint16_t universes[] = {1, 2, 9, 64000 - 1};
  std::array<std::uint8_t, 128> out{};
  ASSERT_EQ(e131::encode_discovery(out, cid, "papilio", 0, 0, universes), 128u);
  const std::uint8_t* b = out.data();
  EXPECT_EQ(u16(b + 16), 0x7000 | (128 - 16));
  EXPECT_EQ(u32(b + 18), 0x00000008u);  // VECTOR_ROOT_E131_EXTENDED
  EXPECT_EQ(u16(b + 38), 0x7000 | (128 - 38));
  EXPECT_EQ(u32(b + 40), 0x00000002u);  // VECTOR_E131_EXTENDED_DISCOVERY
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(b + 44)), "papilio");
  EXPECT_EQ(u32(b + 108), 0u);  // reserved
  EXPECT_EQ(u16(b + 112), 0x7000 | (128 - 112));
  EXPECT_EQ(u32(b + 114), 0x00000001u);  // VECTOR_UNIVERSE_DISCOVERY_UNIVERSE_LIST
  EXPECT_EQ(b[118], 0);                  // page
  EXPECT_EQ(b[119], 0);                  // last page
  EXPECT_EQ(u16(b + 120), 1);
  EXPECT_EQ(u16(b + 126), 63999);
  const e131::Packet p = e131::decode(out);
  ASSERT_TRUE(p.ok()) << e131::to_string(p.error);
  EXPECT_EQ(p.kind, e131::Kind::discovery);
  EXPECT_EQ(p.discovery.universe_count, 4u);
  // E131_DISCOVERY_UNIVERSE's group (Appendix A, section 9.3.1).
  EXPECT_EQ(e131::multicast_group(e131::kDiscoveryUniverse), (239u << 24) | (255u << 16) | (250u << 8) | 214u);
}

}  // namespace

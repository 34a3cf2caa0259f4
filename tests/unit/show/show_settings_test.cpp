// [sacn], [artnet] and [osc] (docs/show-control.md, "Config"): read with bounded getters, every
// error naming the file, the line, the key and a fix; and what `papilio check` says of them.
#include <gtest/gtest.h>

#include <string>

#include "papilio/configfile/parse.hpp"
#include "papilio/show/show_settings.hpp"

namespace {

using namespace papilio::show;
using papilio::configfile::ConfigError;
using papilio::configfile::ConfigSection;

// Reads `text`'s one section (sacn, artnet or osc) as the config loader does.
ShowSettings read(const std::string& text) {
  const toml::table root = papilio::configfile::parse_toml(text, "show.toml");
  ConfigSection top("show.toml", "", &root, 1);
  ShowSettings s;
  if (auto c = top.section("sacn")) read_sacn(*c, s);
  if (auto c = top.section("artnet")) read_artnet(*c, s);
  if (auto c = top.section("osc")) read_osc(*c, s);
  if (auto c = top.section("sacn_out")) read_sacn_out(*c, s);
  return s;
}

// The ConfigError `text` gives: its key and message.
std::string error_of(const std::string& text) {
  try {
    read(text);
  } catch (const ConfigError& e) {
    return e.key() + ": " + e.what();
  }
  return "no error";
}

TEST(ShowSettings, NothingListensUnlessASectionIsThere) {
  const ShowSettings s = read("");
  EXPECT_FALSE(s.any());
  ASSERT_EQ(describe(s).size(), 1u);
  EXPECT_NE(describe(s)[0].find("nothing listens"), std::string::npos);
}

TEST(ShowSettings, ASacnSectionIsReadWhole) {
  const ShowSettings s =
      read("[sacn]\ninterface = \"10.0.0.20\"\nuniverse = 63999\naddress = 508\nallow = [\"10.0.0.5\", \"10.0.0.6\"]\n"
           "loss_timeout_s = 1\non_loss = \"rest\"\nmulticast = false\nport = 6000\n");
  ASSERT_TRUE(s.sacn.patch.enabled);
  EXPECT_EQ(s.sacn.patch.universe, 63999);
  EXPECT_EQ(s.sacn.patch.address, 508);
  EXPECT_EQ(s.sacn.patch.allow, (std::vector<std::uint32_t>{0x0a000005, 0x0a000006}));
  EXPECT_EQ(s.sacn.patch.on_loss, OnLoss::rest);
  EXPECT_DOUBLE_EQ(s.sacn.patch.loss_timeout_s, 1.0);
  EXPECT_FALSE(s.sacn.multicast);
  EXPECT_EQ(s.sacn.port, 6000);
  EXPECT_EQ(describe(s)[0],
            "sACN universe 63999, slots 508..512 (control), on 10.0.0.20:6000 (unicast only), from 2 allowed; lost "
            "after 1 s: rest");
}

TEST(ShowSettings, DefaultsAreTheStandardsOwn) {
  const ShowSettings s = read("[sacn]\ninterface = \"10.0.0.20\"\nuniverse = 1\n[artnet]\ninterface = \"10.0.0.20\"\n"
                              "universe = 0\n[osc]\ninterface = \"127.0.0.1\"\nport = 9000\n");
  EXPECT_EQ(s.sacn.port, 5568);                        // ACN_SDT_MULTICAST_PORT
  EXPECT_EQ(s.artnet.port, 6454);                      // Art-Net's
  EXPECT_DOUBLE_EQ(s.sacn.patch.loss_timeout_s, 2.5);  // E131_NETWORK_DATA_LOSS_TIMEOUT
  EXPECT_EQ(s.sacn.patch.on_loss, OnLoss::hold);
  EXPECT_TRUE(s.sacn.multicast);
  EXPECT_EQ(s.osc.port, 9000);
  EXPECT_EQ(describe(s).size(), 3u);
  EXPECT_NE(describe(s)[0].find("group 239.255.0.1"), std::string::npos);
}

TEST(ShowSettings, EveryErrorNamesItsKeyAndAFix) {
  EXPECT_NE(error_of("[sacn]\nuniverse = 1\n").find("sacn.interface: show.toml:1"), std::string::npos);
  EXPECT_NE(error_of("[sacn]\ninterface = \"eth0\"\nuniverse = 1\n").find("no IPv4 address. Fix:"), std::string::npos);
  EXPECT_NE(error_of("[sacn]\ninterface = \"10.0.0.20\"\n").find("sacn.universe"), std::string::npos);
  // E1.31 section 6.2.7: 1 .. 63999.
  EXPECT_NE(error_of("[sacn]\ninterface = \"10.0.0.20\"\nuniverse = 0\n").find("sacn.universe"), std::string::npos);
  EXPECT_NE(error_of("[sacn]\ninterface = \"10.0.0.20\"\nuniverse = 64000\n").find("sacn.universe"), std::string::npos);
  // A 15-bit Port-Address.
  EXPECT_NE(error_of("[artnet]\ninterface = \"10.0.0.20\"\nuniverse = 32768\n").find("artnet.universe"),
            std::string::npos);
  // Five slots from the address must fit in 512.
  EXPECT_NE(error_of("[sacn]\ninterface = \"10.0.0.20\"\nuniverse = 1\naddress = 509\n").find("sacn.address"),
            std::string::npos);
  EXPECT_NE(error_of("[sacn]\ninterface = \"10.0.0.20\"\nuniverse = 1\nallow = [\"console\"]\n").find("sacn.allow"),
            std::string::npos);
  EXPECT_NE(error_of("[sacn]\ninterface = \"10.0.0.20\"\nuniverse = 1\non_loss = \"freeze\"\n").find("sacn.on_loss"),
            std::string::npos);
  EXPECT_NE(error_of("[osc]\ninterface = \"127.0.0.1\"\n").find("osc.port"), std::string::npos);
  // An unknown key, with a did-you-mean.
  EXPECT_NE(error_of("[sacn]\ninterface = \"10.0.0.20\"\nuniverse = 1\nadress = 3\n").find("did you mean \"address\""),
            std::string::npos);
}

// ---- The direct personality and [sacn_out] ----

TEST(ShowSettings, TheDirectPersonalityTakesTwoSlotsAJointAndMustFit) {
  ShowSettings s = read("[sacn]\ninterface = \"10.0.0.21\"\nuniverse = 2\npersonality = \"direct\"\naddress = 493\n");
  EXPECT_EQ(s.sacn.patch.personality, Personality::direct);
  EXPECT_TRUE(s.direct());
  fit_direct(s, 10, "show.toml");  // slots 493 .. 512
  EXPECT_EQ(s.sacn.patch.joints, 10);
  EXPECT_NE(describe(s)[0].find("slots 493..512 (direct: 10 joints)"), std::string::npos) << describe(s)[0];
  s.sacn.patch.address = 494;
  try {
    fit_direct(s, 10, "show.toml");
    FAIL() << "20 slots from 494 run past the universe";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "address");
    EXPECT_NE(std::string(e.what()).find("end at 513, past the universe's 512. Fix: address = 493 or lower"),
              std::string::npos)
        << e.what();
  }
  // The control personality keeps its own bound (five slots: 508).
  EXPECT_NE(error_of("[sacn]\ninterface = \"10.0.0.21\"\nuniverse = 2\naddress = 509\n").find("address"),
            std::string::npos);
}

TEST(ShowSettings, ASacnOutSectionIsReadWithItsDefaults) {
  const ShowSettings d = read("[sacn_out]\ninterface = \"10.0.0.10\"\n");
  ASSERT_TRUE(d.sacn_out.enabled);
  EXPECT_FALSE(d.any()) << "sending opens no listening socket";
  EXPECT_EQ(d.sacn_out.destination, 0u);  // multicast
  EXPECT_EQ(d.sacn_out.port, 5568);
  EXPECT_EQ(d.sacn_out.universe, 1);
  EXPECT_EQ(d.sacn_out.sync_universe, 1);  // the universe's own
  EXPECT_EQ(d.sacn_out.priority, 100);
  EXPECT_FALSE(d.sacn_out.has_cid);
  const ShowSettings s =
      read("[sacn_out]\ninterface = \"10.0.0.10\"\ndestination = \"10.0.0.21\"\nuniverse = 9\nsync_universe = 0\n"
           "priority = 200\nsource_name = \"stage left\"\ncid = \"6E2A419C-0d57-4b3e-9f11-8c52e470a31d\"\n");
  EXPECT_EQ(s.sacn_out.destination, 0x0a000015u);
  EXPECT_EQ(s.sacn_out.universe, 9);
  EXPECT_EQ(s.sacn_out.sync_universe, 0);
  EXPECT_EQ(s.sacn_out.source_name, "stage left");
  ASSERT_TRUE(s.sacn_out.has_cid);
  EXPECT_EQ(format_uuid(s.sacn_out.cid), "6e2a419c-0d57-4b3e-9f11-8c52e470a31d");
  EXPECT_NE(describe(s).back().find("sACN out from 10.0.0.10 to unicast"), std::string::npos);
}

TEST(ShowSettings, SacnOutErrorsNameTheKeyAndAFix) {
  const std::string head = "[sacn_out]\ninterface = \"10.0.0.10\"\n";
  EXPECT_NE(error_of("[sacn_out]\nuniverse = 1\n")
                .find("[sacn_out] interface: is missing: papilio sends only where told. Fix:"),
            std::string::npos)
      << error_of("[sacn_out]\nuniverse = 1\n");
  EXPECT_NE(error_of(head + "destination = \"broadcast\"\n").find("Fix: destination = \"multicast\""),
            std::string::npos);
  EXPECT_NE(error_of(head + "cid = \"6e2a419c-0d57-4b3e-9f11\"\n").find("is no UUID. Fix:"), std::string::npos);
  EXPECT_NE(error_of(head + "priority = 201\n").find("priority"), std::string::npos);
  EXPECT_NE(error_of(head + "universe = 64000\n").find("universe"), std::string::npos);
  EXPECT_NE(error_of(head + "source_name = \"" + std::string(64, 'x') + "\"\n").find("63 bytes"), std::string::npos);
  EXPECT_NE(error_of(head + "destinaton = \"10.0.0.2\"\n").find("did you mean"), std::string::npos);
}

TEST(ShowSettings, UuidsReadAndWriteTheirTextForm) {
  papilio::show::e131::Cid c{};
  EXPECT_FALSE(parse_uuid("6e2a419c0d574b3e9f118c52e470a31d", c));      // no dashes
  EXPECT_FALSE(parse_uuid("6e2a419c-0d57-4b3e-9f11-8c52e470a31g", c));  // not hex
  ASSERT_TRUE(parse_uuid("00112233-4455-6677-8899-aabbccddeeff", c));
  EXPECT_EQ(c[0], 0x00);
  EXPECT_EQ(c[15], 0xff);
  EXPECT_EQ(format_uuid(c), "00112233-4455-6677-8899-aabbccddeeff");
}

}  // namespace

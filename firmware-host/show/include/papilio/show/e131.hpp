#pragma once
// The E1.31 (Streaming ACN, "sACN") packets a lighting console sends, decoded as ANSI E1.31-2018
// lays them out (its section 4, tables 4-1 to 4-3; docs/show-control.md). Pure: bytes in, a view
// of the packet or the first rule it breaks out; no I/O, no allocation. The views point into the
// datagram, which must outlive them.
#include <array>
#include <cstdint>
#include <span>
#include <string_view>

namespace papilio::show::e131 {

/// ACN_SDT_MULTICAST_PORT (Appendix A): the port every E1.31 source sends to.
inline constexpr std::uint16_t kPort = 5568;
/// Universe numbers a data packet may carry (section 6.2.7).
inline constexpr std::uint16_t kUniverseMin = 1, kUniverseMax = 63999;
/// Priority 0..200, 100 the default (section 6.2.3).
inline constexpr std::uint8_t kPriorityMax = 200;
/// E131_NETWORK_DATA_LOSS_TIMEOUT (Appendix A, section 6.7.1): a source silent this long is lost.
inline constexpr double kNetworkDataLossTimeoutS = 2.5;

/// The first rule a datagram breaks, in the order the decoder checks them.
enum class Error : std::uint8_t {
  none,
  truncated,             ///< shorter than its packet's fixed part
  preamble,              ///< preamble size is not 0x0010 (section 5.1)
  postamble,             ///< post-amble size is not 0 (section 5.2)
  packet_identifier,     ///< not "ASC-E1.17\0\0\0" (section 5.3)
  root_flags_length,     ///< root layer flags not 0x7, or its length not the datagram's (section 5.4)
  root_vector,           ///< neither VECTOR_ROOT_E131_DATA nor _EXTENDED (section 5.5)
  framing_flags_length,  ///< framing layer flags or length (section 6.2.1, 6.3.1, 6.4.1)
  framing_vector,        ///< not a vector its root vector allows (section 6.2.1, 6.3.1, 6.4.1)
  priority,              ///< above 200 (section 6.2.3)
  universe,              ///< 0 or above 63999 (section 6.2.7)
  dmp_flags_length,      ///< DMP layer flags or length (section 7.1)
  dmp_vector,            ///< not VECTOR_DMP_SET_PROPERTY 0x02 (section 7.2)
  address_data_type,     ///< not 0xa1 (section 7.3)
  first_address,         ///< first property address not 0 (section 7.4)
  address_increment,     ///< address increment not 1 (section 7.5)
  property_count,        ///< property value count outside 1..513 (section 7.6)
  discovery_layer,       ///< universe discovery layer flags, length or vector (section 8)
};
inline constexpr std::size_t kErrorCount = static_cast<std::size_t>(Error::discovery_layer) + 1;

/// What kind of packet it is (the root and framing vectors together).
enum class Kind : std::uint8_t { data, sync, discovery };

/// A component's identifier, a UUID (section 5.6): it tells sources apart.
using Cid = std::array<std::uint8_t, 16>;

/// An E1.31 data packet (table 4-1).
struct Data {
  std::string_view source_name;  ///< up to its first NUL, at most 64 bytes (section 6.2.2)
  std::uint8_t priority = 100;
  std::uint16_t sync_address = 0;  ///< 0: not synchronised (section 6.2.4)
  std::uint8_t sequence = 0;       ///< section 6.2.5
  bool preview = false;            ///< Preview_Data, options bit 7: for visualisers, not the show (6.2.6)
  bool terminated = false;         ///< Stream_Terminated, bit 6: the source is leaving (6.2.6)
  bool force_sync = false;         ///< Force_Synchronization, bit 5 (6.2.6)
  std::uint16_t universe = 0;
  std::uint8_t start_code = 0;          ///< DMX512-A start code; 0 is level data (section 7.7)
  std::span<const std::uint8_t> slots;  ///< the 0..512 slots after the start code
};

/// A universe synchronisation packet (table 4-2).
struct Sync {
  std::uint8_t sequence = 0;
  std::uint16_t sync_address = 0;
};

/// A universe discovery packet (table 4-3): which universes a source sends.
struct Discovery {
  std::string_view source_name;
  std::uint8_t page = 0, last_page = 0;
  std::size_t universe_count = 0;
};

/// A decoded datagram: `error` is none and `kind` says which of the packets below holds it.
struct Packet {
  Error error = Error::none;
  Kind kind = Kind::data;
  Cid cid{};
  Data data;
  Sync sync;
  Discovery discovery;
  bool ok() const { return error == Error::none; }
};

/// Decodes one UDP datagram. Every field E1.31 fixes is checked, and every PDU's length against
/// the datagram's, so a packet that decodes is one a conforming source sent.
Packet decode(std::span<const std::uint8_t> datagram);

/// E1.31's sequence rule (section 6.7.2): a packet whose sequence number is at most 0 but more than
/// -20 after the last one's (as a signed 8-bit difference) is old or a duplicate, and is dropped.
constexpr bool out_of_order(std::uint8_t last, std::uint8_t next) {
  const auto diff = static_cast<std::int8_t>(static_cast<std::uint8_t>(next - last));
  return diff <= 0 && diff > -20;
}

/// The IPv4 multicast group of `universe` (section 9.3.1): 239.255.{high byte}.{low byte}, host order.
constexpr std::uint32_t multicast_group(std::uint16_t universe) {
  return (239u << 24) | (255u << 16) | static_cast<std::uint32_t>(universe);
}

// ---- Sending (papilio as the conductor, sacn_sender.hpp) ----

/// A full data packet (512 slots) and a sync packet, in bytes (tables 4-1 and 4-2).
inline constexpr std::size_t kDataPacketMax = 638, kSyncPacketSize = 49;
/// E131_DISCOVERY_UNIVERSE and E131_UNIVERSE_DISCOVERY_INTERVAL (Appendix A): a source sends the
/// list of its universes on universe 64214 (group 239.255.250.214) every 10 s (section 12).
inline constexpr std::uint16_t kDiscoveryUniverse = 64214;
inline constexpr double kUniverseDiscoveryIntervalS = 10.0;
/// The universes one discovery page lists (section 8).
inline constexpr std::size_t kDiscoveryPageUniverses = 512;

/// The fields of a data packet a source chooses.
struct DataHeader {
  Cid cid{};
  std::string_view source_name;  ///< up to 63 bytes are sent, NUL-terminated (section 6.2.2)
  std::uint8_t priority = 100;
  std::uint16_t sync_address = 0;
  std::uint8_t sequence = 0;
  bool preview = false, terminated = false, force_sync = false;
  std::uint16_t universe = 1;
};

/// Writes a data packet carrying start code 0 and `slots` (at most 512) into `out`, which holds at
/// least 126 + slots.size() bytes; returns its size. Every field as table 4-1 lays it out.
std::size_t encode_data(std::span<std::uint8_t> out, const DataHeader& h, std::span<const std::uint8_t> slots);
/// Writes a universe discovery packet (table 4-3), page `page` of `last_page`, listing `universes`
/// (at most 512, sorted ascending, as section 8 asks) into `out`, which holds at least 120 + 2 ×
/// universes.size() bytes; returns its size.
std::size_t encode_discovery(std::span<std::uint8_t> out, const Cid& cid, std::string_view source_name,
                             std::uint8_t page, std::uint8_t last_page, std::span<const std::uint16_t> universes);
/// Writes a universe synchronisation packet (table 4-2) into `out` (at least 49 bytes); returns 49.
std::size_t encode_sync(std::span<std::uint8_t> out, const Cid& cid, std::uint8_t sequence, std::uint16_t sync_address);

/// The error's name, for the counters in `papilio status` ("preamble", "universe", ...).
const char* to_string(Error e);

}  // namespace papilio::show::e131

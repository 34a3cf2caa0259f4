#include "papilio/show/e131.hpp"

#include <algorithm>
#include <cstring>

namespace papilio::show::e131 {
namespace {

// Offsets of table 4-1 (the data packet); the sync and discovery packets share the first 44 bytes.
constexpr std::size_t kRootFlagsLength = 16, kRootVector = 18, kCid = 22, kFramingFlagsLength = 38, kFramingVector = 40,
                      kSourceName = 44, kSourceNameLength = 64, kPriority = 108, kSyncAddress = 109, kSequence = 111,
                      kOptions = 112, kUniverse = 113, kDmpFlagsLength = 115, kDmpVector = 117, kAddressDataType = 118,
                      kFirstAddress = 119, kAddressIncrement = 121, kPropertyCount = 123, kPropertyValues = 125;
// Table 4-2: the sync packet is 49 bytes.
constexpr std::size_t kSyncSequence = 44, kSyncAddressField = 45, kSyncSize = 49;
// Table 4-3: the discovery packet's own layer after the reserved bytes 108..111.
constexpr std::size_t kDiscoveryFlagsLength = 112, kDiscoveryVector = 114, kDiscoveryPage = 118,
                      kDiscoveryLastPage = 119, kDiscoveryList = 120;

constexpr std::uint32_t kVectorRootData = 0x00000004, kVectorRootExtended = 0x00000008, kVectorDataPacket = 0x00000002,
                        kVectorExtendedSync = 0x00000001, kVectorExtendedDiscovery = 0x00000002,
                        kVectorDiscoveryUniverseList = 0x00000001;
constexpr std::uint8_t kVectorDmpSetProperty = 0x02, kAddressDataTypeValue = 0xa1;
constexpr std::uint8_t kPreviewBit = 0x80, kTerminatedBit = 0x40, kForceSyncBit = 0x20;
constexpr std::uint8_t kPacketIdentifier[12] = {'A', 'S', 'C', '-', 'E', '1', '.', '1', '7', 0, 0, 0};

std::uint16_t u16(std::span<const std::uint8_t> d, std::size_t at) {
  return static_cast<std::uint16_t>((d[at] << 8) | d[at + 1]);
}
std::uint32_t u32(std::span<const std::uint8_t> d, std::size_t at) {
  return (std::uint32_t{d[at]} << 24) | (std::uint32_t{d[at + 1]} << 16) | (std::uint32_t{d[at + 2]} << 8) | d[at + 3];
}
// A PDU's flags and length (section 5.4 and its like in each layer): the flags are 0x7 and the
// length counts from the field to the datagram's end, since every E1.31 PDU is the last of its
// datagram.
bool flags_length_ok(std::span<const std::uint8_t> d, std::size_t at) {
  const std::uint16_t v = u16(d, at);
  return (v >> 12) == 0x7 && (v & 0x0fff) == d.size() - at;
}
std::string_view name_at(std::span<const std::uint8_t> d, std::size_t at) {
  const char* p = reinterpret_cast<const char*>(d.data() + at);
  return {p, static_cast<std::size_t>(std::find(p, p + kSourceNameLength, '\0') - p)};
}

Packet fail(Error e) {
  Packet p;
  p.error = e;
  return p;
}

Packet decode_data(std::span<const std::uint8_t> d, Packet p) {
  if (d.size() < kPropertyValues + 1) return fail(Error::truncated);
  if (!flags_length_ok(d, kFramingFlagsLength)) return fail(Error::framing_flags_length);
  if (u32(d, kFramingVector) != kVectorDataPacket) return fail(Error::framing_vector);
  Data& x = p.data;
  x.source_name = name_at(d, kSourceName);
  x.priority = d[kPriority];
  if (x.priority > kPriorityMax) return fail(Error::priority);
  x.sync_address = u16(d, kSyncAddress);
  x.sequence = d[kSequence];
  x.preview = (d[kOptions] & kPreviewBit) != 0;
  x.terminated = (d[kOptions] & kTerminatedBit) != 0;
  x.force_sync = (d[kOptions] & kForceSyncBit) != 0;
  x.universe = u16(d, kUniverse);
  if (x.universe < kUniverseMin || x.universe > kUniverseMax) return fail(Error::universe);
  if (!flags_length_ok(d, kDmpFlagsLength)) return fail(Error::dmp_flags_length);
  if (d[kDmpVector] != kVectorDmpSetProperty) return fail(Error::dmp_vector);
  if (d[kAddressDataType] != kAddressDataTypeValue) return fail(Error::address_data_type);
  if (u16(d, kFirstAddress) != 0) return fail(Error::first_address);
  if (u16(d, kAddressIncrement) != 1) return fail(Error::address_increment);
  const std::uint16_t count = u16(d, kPropertyCount);
  // 1..513 values (the start code and up to 512 slots), exactly the datagram's rest.
  if (count < 1 || count > 513 || kPropertyValues + count != d.size()) return fail(Error::property_count);
  x.start_code = d[kPropertyValues];
  x.slots = d.subspan(kPropertyValues + 1, count - 1u);
  p.kind = Kind::data;
  return p;
}

Packet decode_extended(std::span<const std::uint8_t> d, Packet p) {
  if (d.size() < kFramingVector + 4) return fail(Error::truncated);
  const std::uint32_t vector = u32(d, kFramingVector);
  if (vector == kVectorExtendedSync) {
    if (d.size() < kSyncSize) return fail(Error::truncated);
    // Fixed at 49 bytes: a framing length of 11 (table 4-2).
    if (d.size() != kSyncSize || !flags_length_ok(d, kFramingFlagsLength)) return fail(Error::framing_flags_length);
    p.sync.sequence = d[kSyncSequence];
    p.sync.sync_address = u16(d, kSyncAddressField);
    p.kind = Kind::sync;
    return p;
  }
  if (vector != kVectorExtendedDiscovery) return fail(Error::framing_vector);
  if (d.size() < kDiscoveryList) return fail(Error::truncated);
  if (!flags_length_ok(d, kFramingFlagsLength)) return fail(Error::framing_flags_length);
  const std::size_t list = d.size() - kDiscoveryList;
  // Up to 512 universes a page, two bytes each (section 8).
  if (!flags_length_ok(d, kDiscoveryFlagsLength) || u32(d, kDiscoveryVector) != kVectorDiscoveryUniverseList ||
      list % 2 != 0 || list > 1024)
    return fail(Error::discovery_layer);
  p.discovery.source_name = name_at(d, kSourceName);
  p.discovery.page = d[kDiscoveryPage];
  p.discovery.last_page = d[kDiscoveryLastPage];
  p.discovery.universe_count = list / 2;
  p.kind = Kind::discovery;
  return p;
}

}  // namespace

Packet decode(std::span<const std::uint8_t> d) {
  // The root layer every packet shares (section 5), through the CID.
  if (d.size() < kFramingFlagsLength + 2) return fail(Error::truncated);
  if (u16(d, 0) != 0x0010) return fail(Error::preamble);
  if (u16(d, 2) != 0x0000) return fail(Error::postamble);
  if (std::memcmp(d.data() + 4, kPacketIdentifier, sizeof kPacketIdentifier) != 0)
    return fail(Error::packet_identifier);
  if (!flags_length_ok(d, kRootFlagsLength)) return fail(Error::root_flags_length);
  Packet p;
  std::copy_n(d.begin() + kCid, p.cid.size(), p.cid.begin());
  switch (u32(d, kRootVector)) {
    case kVectorRootData: return decode_data(d, p);
    case kVectorRootExtended: return decode_extended(d, p);
    default: return fail(Error::root_vector);
  }
}

namespace {
void put16(std::span<std::uint8_t> d, std::size_t at, std::size_t v) {
  d[at] = static_cast<std::uint8_t>(v >> 8);
  d[at + 1] = static_cast<std::uint8_t>(v);
}
void put32(std::span<std::uint8_t> d, std::size_t at, std::uint32_t v) {
  put16(d, at, v >> 16);
  put16(d, at + 2, v & 0xffff);
}
// Flags 0x7 and the PDU's length from `at` to the packet's end (section 5.4).
void put_flags_length(std::span<std::uint8_t> d, std::size_t at, std::size_t end) {
  put16(d, at, 0x7000u | (end - at));
}

// The root layer (section 5) through the CID, for a packet of `size` bytes.
void put_root(std::span<std::uint8_t> d, std::size_t size, std::uint32_t vector, const Cid& cid) {
  put16(d, 0, 0x0010);  // preamble size
  put16(d, 2, 0x0000);  // post-amble size
  std::copy_n(kPacketIdentifier, sizeof kPacketIdentifier, d.begin() + 4);
  put_flags_length(d, kRootFlagsLength, size);
  put32(d, kRootVector, vector);
  std::copy(cid.begin(), cid.end(), d.begin() + kCid);
}
}  // namespace

std::size_t encode_data(std::span<std::uint8_t> out, const DataHeader& h, std::span<const std::uint8_t> slots) {
  const std::size_t n = std::min<std::size_t>(slots.size(), 512);
  const std::size_t size = kPropertyValues + 1 + n;
  std::fill_n(out.begin(), size, std::uint8_t{0});
  put_root(out, size, kVectorRootData, h.cid);
  put_flags_length(out, kFramingFlagsLength, size);
  put32(out, kFramingVector, kVectorDataPacket);
  std::copy_n(h.source_name.begin(), std::min<std::size_t>(h.source_name.size(), kSourceNameLength - 1),
              out.begin() + kSourceName);  // the rest is NUL
  out[kPriority] = std::min(h.priority, kPriorityMax);
  put16(out, kSyncAddress, h.sync_address);
  out[kSequence] = h.sequence;
  out[kOptions] = static_cast<std::uint8_t>((h.preview ? kPreviewBit : 0) | (h.terminated ? kTerminatedBit : 0) |
                                            (h.force_sync ? kForceSyncBit : 0));
  put16(out, kUniverse, h.universe);
  put_flags_length(out, kDmpFlagsLength, size);
  out[kDmpVector] = kVectorDmpSetProperty;
  out[kAddressDataType] = kAddressDataTypeValue;
  put16(out, kFirstAddress, 0);
  put16(out, kAddressIncrement, 1);
  put16(out, kPropertyCount, n + 1);
  out[kPropertyValues] = 0;  // the DMX512-A start code of level data
  std::copy_n(slots.begin(), n, out.begin() + kPropertyValues + 1);
  return size;
}

std::size_t encode_discovery(std::span<std::uint8_t> out, const Cid& cid, std::string_view source_name,
                             std::uint8_t page, std::uint8_t last_page, std::span<const std::uint16_t> universes) {
  const std::size_t n = std::min(universes.size(), kDiscoveryPageUniverses);
  const std::size_t size = kDiscoveryList + 2 * n;
  std::fill_n(out.begin(), size, std::uint8_t{0});
  put_root(out, size, kVectorRootExtended, cid);
  put_flags_length(out, kFramingFlagsLength, size);
  put32(out, kFramingVector, kVectorExtendedDiscovery);
  std::copy_n(source_name.begin(), std::min<std::size_t>(source_name.size(), kSourceNameLength - 1),
              out.begin() + kSourceName);  // octets 108-111 reserved, 0
  put_flags_length(out, kDiscoveryFlagsLength, size);
  put32(out, kDiscoveryVector, kVectorDiscoveryUniverseList);
  out[kDiscoveryPage] = page;
  out[kDiscoveryLastPage] = last_page;
  for (std::size_t i = 0; i < n; ++i) put16(out, kDiscoveryList + 2 * i, universes[i]);
  return size;
}

std::size_t encode_sync(std::span<std::uint8_t> out, const Cid& cid, std::uint8_t sequence,
                        std::uint16_t sync_address) {
  std::fill_n(out.begin(), kSyncSize, std::uint8_t{0});
  put_root(out, kSyncSize, kVectorRootExtended, cid);
  put_flags_length(out, kFramingFlagsLength, kSyncSize);
  put32(out, kFramingVector, kVectorExtendedSync);
  out[kSyncSequence] = sequence;
  put16(out, kSyncAddressField, sync_address);
  return kSyncSize;  // octets 47-48 reserved, 0
}

const char* to_string(Error e) {
  switch (e) {
    case Error::none: return "none";
    case Error::truncated: return "truncated";
    case Error::preamble: return "preamble";
    case Error::postamble: return "postamble";
    case Error::packet_identifier: return "packet_identifier";
    case Error::root_flags_length: return "root_flags_length";
    case Error::root_vector: return "root_vector";
    case Error::framing_flags_length: return "framing_flags_length";
    case Error::framing_vector: return "framing_vector";
    case Error::priority: return "priority";
    case Error::universe: return "universe";
    case Error::dmp_flags_length: return "dmp_flags_length";
    case Error::dmp_vector: return "dmp_vector";
    case Error::address_data_type: return "address_data_type";
    case Error::first_address: return "first_address";
    case Error::address_increment: return "address_increment";
    case Error::property_count: return "property_count";
    case Error::discovery_layer: return "discovery_layer";
  }
  return "?";
}

}  // namespace papilio::show::e131

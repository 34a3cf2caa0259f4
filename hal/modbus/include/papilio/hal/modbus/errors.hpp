#pragma once
// What a failed libmodbus call means, by kind: the counters and the recovery follow from it.
#include <string>

namespace papilio::hal::modbus {

enum class Fault {
  none,
  timeout,    ///< no (complete) reply in time: ETIMEDOUT
  crc,        ///< RTU reply with a bad CRC: EMBBADCRC
  bad_reply,  ///< a reply that makes no sense: wrong transaction/slave id, length, data (EMBBADDATA,
              ///< EMBMDATA, EMBBADSLAVE, EMBBADEXC, EMBUNKEXC): garbage on the line
  exception,  ///< the board answered with a Modbus exception (EMBXILFUN .. EMBXGTAR)
  io,         ///< the link failed: reset, refused, closed, device gone
};

/// Classifies an errno left by a libmodbus call.
Fault classify(int err);
/// A short name: "timeout", "CRC error", ...
const char* to_string(Fault f);
/// The Modbus exception code in an errno (1..11), or 0 when it is not an exception.
int exception_code(int err);
/// libmodbus's message for an errno (modbus_strerror).
std::string error_text(int err);

}  // namespace papilio::hal::modbus

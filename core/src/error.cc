#include "stride/core/error.h"

namespace stride::internal {

void ThrowInternal(const char* condition, const char* file, int line, const std::string& detail) {
  std::ostringstream msg;
  msg << "internal error: check '" << condition << "' failed at " << file << ":" << line;
  if (!detail.empty()) msg << ": " << detail;
  throw InternalError(msg.str());
}

}  // namespace stride::internal

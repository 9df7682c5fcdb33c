// The current time as an ISO 8601 UTC string ("2026-12-14T21:50:00Z"): the creation times recorded in saved
// bases, model manifests and training operations.
#pragma once

#include <string>

namespace meshae {

std::string UtcTimestamp();

}  // namespace meshae

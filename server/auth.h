// Optional bearer-token authentication: when a token is configured, every meshae.v1 call must carry the metadata
// "authorization: Bearer <token>" (compared in constant time). Health and reflection are separate services and
// stay open.
#pragma once

#include <string>

#include <grpcpp/server_context.h>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace meshae::server {

// The token file's content with surrounding whitespace trimmed; NotFound / InvalidArgument (empty token) naming
// the file.
absl::StatusOr<std::string> ReadTokenFile(const std::string& path);

// Equal strings in time independent of where they differ.
bool ConstantTimeEquals(const std::string& a, const std::string& b);

class BearerAuth {
 public:
  // Empty token: authentication off, every call allowed.
  explicit BearerAuth(std::string token = "") : token_(std::move(token)) {}
  bool enabled() const { return !token_.empty(); }
  // OK, or Unauthenticated "missing or wrong bearer token" (mapped to the wire like every other refusal).
  absl::Status Check(const grpc::ServerContextBase& context) const;

 private:
  std::string token_;
};

}  // namespace meshae::server

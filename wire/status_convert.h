// absl::Status <-> grpc::Status, the one translation between core errors and the wire, used by the server for
// what it answers and by the client for what it receives. Both use the google.rpc.Code numbering, so every code
// maps 1:1 and the message is kept as it is.
#pragma once

#include <grpcpp/support/status.h>

#include "absl/status/status.h"

namespace meshae::wire {

grpc::Status ToGrpcStatus(const absl::Status& status);
absl::Status FromGrpcStatus(const grpc::Status& status);

}  // namespace meshae::wire

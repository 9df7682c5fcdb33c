#include "core/distributed/rendezvous.h"

#include <cmath>
#include <cstdlib>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

namespace meshae::distributed {
namespace {

// The first 32 characters of a value, for error messages that quote what they refuse.
std::string Quote(const std::string& value) {
  return absl::StrCat("'", value.substr(0, 32), value.size() > 32 ? "...'" : "'");
}

absl::StatusOr<int> ParseInt(const std::string& value, const std::string& where) {
  int parsed = 0;
  if (!absl::SimpleAtoi(value, &parsed)) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": expected an integer, got ", Quote(value)));
  }
  return parsed;
}

// HOST:PORT or HOST; IPv6 literals in brackets ([::1]:29500).
absl::Status ParseMaster(const std::string& master, std::string& host, std::optional<int>& port) {
  std::string rest = master;
  if (!rest.empty() && rest.front() == '[') {
    const size_t close = rest.find(']');
    if (close == std::string::npos) return absl::InvalidArgumentError(absl::StrCat("--master: unclosed '[' in ", Quote(master)));
    host = rest.substr(1, close - 1);
    rest = rest.substr(close + 1);
    if (rest.empty()) return absl::OkStatus();
    if (rest.front() != ':') return absl::InvalidArgumentError(absl::StrCat("--master: expected HOST:PORT, got ", Quote(master)));
    absl::StatusOr<int> p = ParseInt(rest.substr(1), "--master port");
    if (!p.ok()) return p.status();
    port = *p;
    return absl::OkStatus();
  }
  const size_t colon = rest.rfind(':');
  if (colon == std::string::npos) {
    host = rest;
    return absl::OkStatus();
  }
  if (rest.find(':') != colon) {
    return absl::InvalidArgumentError(absl::StrCat("--master: put an IPv6 host in brackets, got ", Quote(master)));
  }
  host = rest.substr(0, colon);
  absl::StatusOr<int> p = ParseInt(rest.substr(colon + 1), "--master port");
  if (!p.ok()) return p.status();
  port = *p;
  return absl::OkStatus();
}

}  // namespace

EnvironmentLookup ProcessEnvironment() {
  return [](const std::string& name) -> std::optional<std::string> {
    const char* value = std::getenv(name.c_str());
    if (value == nullptr) return std::nullopt;
    return std::string(value);
  };
}

absl::StatusOr<RendezvousOptions> ResolveRendezvous(const RendezvousFlags& flags,
                                                    const EnvironmentLookup& environment) {
  RendezvousOptions out;
  const auto from_environment = [&](const char* name) -> std::optional<std::string> {
    if (!environment) return std::nullopt;
    std::optional<std::string> value = environment(name);
    if (value && value->empty()) return std::nullopt;  // VAR= counts as unset, as the launchers treat it
    return value;
  };
  // A flag's value, else the variable's, else `fallback`.
  const auto flag_or_environment = [&](const std::optional<int>& flag, const char* name,
                                       int fallback) -> absl::StatusOr<int> {
    if (flag) return *flag;
    if (std::optional<std::string> v = from_environment(name)) return ParseInt(*v, name);
    return fallback;
  };
  absl::StatusOr<int> world_size = flag_or_environment(flags.world_size, "WORLD_SIZE", out.world_size);
  if (!world_size.ok()) return world_size.status();
  out.world_size = *world_size;
  const std::string world_source = flags.world_size ? "--world-size" : "WORLD_SIZE";
  if (out.world_size < 1 || out.world_size > kMaxWorldSize) {
    return absl::InvalidArgumentError(
        absl::StrCat(world_source, ": need 1 <= world size <= ", kMaxWorldSize, ", got ", out.world_size));
  }
  absl::StatusOr<int> rank = flag_or_environment(flags.rank, "RANK", out.rank);
  if (!rank.ok()) return rank.status();
  out.rank = *rank;
  if (out.rank < 0 || out.rank >= out.world_size) {
    return absl::InvalidArgumentError(absl::StrCat(flags.rank ? "--rank" : "RANK", ": need 0 <= rank < world size (",
                                                   out.world_size, "), got ", out.rank));
  }
  std::optional<int> port;
  if (flags.master) {
    if (absl::Status s = ParseMaster(*flags.master, out.master_host, port); !s.ok()) return s;
  } else if (std::optional<std::string> v = from_environment("MASTER_ADDR")) {
    out.master_host = *v;
  }
  std::string port_source = "--master port";
  if (!port) {
    if (std::optional<std::string> v = from_environment("MASTER_PORT")) {
      absl::StatusOr<int> n = ParseInt(*v, "MASTER_PORT");
      if (!n.ok()) return n.status();
      port = *n;
      port_source = "MASTER_PORT";
    }
  }
  if (port) out.master_port = *port;
  if (out.master_host.empty()) {
    return absl::InvalidArgumentError(flags.master ? "--master: empty host" : "MASTER_ADDR: empty host");
  }
  if (out.master_port < 1 || out.master_port > 65535) {
    return absl::InvalidArgumentError(absl::StrCat(port_source, ": need a port in [1, 65535], got ", out.master_port));
  }
  if (flags.timeout_seconds) out.timeout_seconds = *flags.timeout_seconds;
  if (!(out.timeout_seconds > 0) || !std::isfinite(out.timeout_seconds)) {
    return absl::InvalidArgumentError(
        absl::StrCat("collective timeout: must be finite and > 0 seconds, got ", out.timeout_seconds));
  }
  return out;
}

}  // namespace meshae::distributed

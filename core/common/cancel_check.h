// Cooperative cancellation of long work (docs/design.md section 9.5): the caller passes a CancelCheck, and the
// work consults it at its natural steps (between the stages of an Encode, between Lanczos steps of an eigensolve,
// between ZoomOut iterations, after every training step) and stops with the status it returns.
#pragma once

#include <functional>
#include <utility>

#include "absl/status/status.h"

namespace meshae {

// OK to go on; otherwise the status to stop with (e.g. DeadlineExceeded, Cancelled). Empty: never cancelled.
// Called often (every few milliseconds of work), so it must be cheap and thread-safe.
using CancelCheck = std::function<absl::Status()>;

inline absl::Status CheckCancel(const CancelCheck& cancel) { return cancel ? cancel() : absl::OkStatus(); }

// Thrown by CancelPoint inside numerical code whose callbacks cannot return a status (Spectra's operator, the
// block Lanczos operator), and caught where that code was entered, which turns it back into `status`. Never
// thrown across a parallel region: the points sit where one thread drives the iteration.
struct CancelledWork {
  absl::Status status;
};

inline void CancelPoint(const CancelCheck& cancel) {
  if (!cancel) return;
  if (absl::Status s = cancel(); !s.ok()) throw CancelledWork{std::move(s)};
}

}  // namespace meshae

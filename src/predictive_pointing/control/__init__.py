"""Control layer: mirror model, PID of eq. (1), timing rules, closed-loop servo simulation,
control-aware linear feedforward and PID tuning (see ``docs/ARCHITECTURE.md``)."""

from .closed_loop import ServoLoop
from .feedforward import FeedforwardFIR, feedforward_sensitivity, fit_feedforward
from .mirror import mirror_tf, step_response
from .pid import PIDGains, pid_tf
from .timing import TimingModel
from .tuning import PIDResult, tune_pid

__all__ = [
    "FeedforwardFIR",
    "PIDGains",
    "PIDResult",
    "ServoLoop",
    "TimingModel",
    "feedforward_sensitivity",
    "fit_feedforward",
    "mirror_tf",
    "pid_tf",
    "step_response",
    "tune_pid",
]

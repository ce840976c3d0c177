"""Many twins of one model in one process, on MuJoCo's batch stepper (:mod:`pamtwin.batch.core`)."""
from pamtwin.batch.core import Batch, Member, MemberDrivers, log_sinks, run_batch, structure_key

__all__ = ["Batch", "Member", "MemberDrivers", "log_sinks", "run_batch", "structure_key"]

"""The trajectory executor's status and abort."""

from __future__ import annotations

from fastapi import APIRouter

from voliro_gcs.api.deps import Authorized, ServicesDep
from voliro_gcs.state.models import ExecutorStatus

router = APIRouter(prefix="/executor", tags=["executor"])


@router.get("")
def executor_status(services: ServicesDep) -> ExecutorStatus:
    return services.executor.snapshot()


@router.post("/abort", dependencies=[Authorized])
async def abort(services: ServicesDep) -> ExecutorStatus:
    """Stop streaming setpoints and switch the vehicle to HOLD (also when nothing runs)."""
    return await services.executor.abort()

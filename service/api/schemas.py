"""Pydantic models at the edge: separate create and public shapes per resource."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

ID_MAX = 2**31 - 1
"""Largest row id: the id columns are ``INTEGER`` (32-bit on PostgreSQL). A larger id is
refused (422), never sent to the driver."""

DbId = Annotated[int, Field(ge=1, le=ID_MAX)]
"""A row id in a request body."""


def _as_utc(value: datetime) -> datetime:
    """A time without an offset is UTC (as in ``service.records.parse_start``)."""
    return value.replace(tzinfo=UTC) if value.tzinfo is None else value.astimezone(UTC)


UtcDatetime = Annotated[datetime, AfterValidator(_as_utc)]
"""An ISO 8601 time in a request, made timezone-aware (naive = UTC) so bounds compare."""


class Open(BaseModel):
    """A public answer that may carry more fields than listed."""

    model_config = ConfigDict(extra="allow")


class Health(BaseModel):
    status: str
    database: str
    version: str
    open_access: bool


class SensorIn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    s_m: float
    note: str | None = None


class CableCreate(BaseModel):
    """``{"name", "preset"}`` (optionally with overrides) or the full CONTRACT cable form."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"examples": [{"name": "SH7-C12", "preset": "papaloapan-sh7-c12"}]},
    )
    name: str = Field(min_length=1, max_length=200)
    preset: str | None = None
    E_pa: float | None = None
    A_m2: float | None = None
    m_kg_per_m: float | None = None
    L_m: float | None = None
    R_m: float | None = None
    L0_m: float | None = None
    c_node_kg_per_s: float | None = None
    nodes: int | None = None
    H_n: float | None = None
    V_n: float | None = None
    D_m: float | None = None
    EI_nm2: float | None = None
    C_D: float | None = None
    alpha_per_k: float | None = None
    sensor: SensorIn | None = None


class CablePublic(Open):
    id: int
    name: str
    preset: str | None
    created_at: datetime


class RecordPublic(Open):
    id: int
    cable_id: int
    start: datetime
    sample_rate_hz: float
    n_samples: int
    duration_s: float
    axes: list[str]
    conditions: dict[str, float]
    source: str | None
    created_at: datetime


class RecordStored(BaseModel):
    id: int
    cable: str
    start: datetime
    n_samples: int
    sample_rate_hz: float
    axes: list[str]
    duplicate: bool = False


class RecordList(BaseModel):
    cable: str
    count: int
    total: int
    records: list[RecordPublic]


class IngestResult(Open):
    file: str
    sha256: str
    file_id: int | None
    new: int
    duplicates: int
    already_ingested: bool
    records: list[dict[str, Any]]
    message: str


class RecordSelection(BaseModel):
    """Which stored records: ``record_ids``, or a time range ``[start, end)`` (else all)."""

    model_config = ConfigDict(extra="forbid")
    record_ids: list[DbId] | None = Field(default=None, max_length=5000)
    start: UtcDatetime | None = None
    end: UtcDatetime | None = None


class IdentificationCreate(RecordSelection):
    n_modes: int | None = Field(default=None, ge=1, le=40)
    f_max_hz: float | None = Field(default=None, gt=0)
    prior_hz: list[float] | None = None
    prior_rel_std: float | None = Field(
        default=None,
        gt=0,
        le=0.2,
        description="the prior's common relative 1σ (needs prior_hz): broad modes are then "
        "reported on the series fitted with the prior's f0 (frequency_source 'series_prior')",
    )
    model_prior: bool = Field(
        default=False,
        description="centre the search on the cable model's frequencies: the newest stored "
        "calibration's model with its stated frequency_rel_std as prior_rel_std, else the "
        "stored cable's (no std); excludes prior_hz, a given prior_rel_std wins",
    )


class CalibrationCreate(RecordSelection):
    """From an earlier identification, measured frequencies, or records (identified first)."""

    identification_id: DbId | None = None
    frequencies: list[tuple[int, float, float]] | None = Field(
        default=None, description="[n, frequency_hz, std_hz] triples"
    )
    plane: str = "out"
    bin_width_hz: float | None = Field(default=None, gt=0)
    n_modes: int | None = Field(default=None, ge=1, le=40)


class AnalysisPublic(Open):
    id: int
    cable: str
    created_at: datetime


class JobAccepted(BaseModel):
    job_id: int
    state: str
    href: str


class JobPublic(Open):
    id: int
    kind: str
    state: str
    progress: float
    result: dict[str, Any] | None
    error: str | None

"""Runtime configuration, read from ``FLATCAD_*`` environment variables (pydantic-settings)."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from cad.formula import ParseLimits
from service.store import Access

_PARSE = ParseLimits()


class Settings(BaseSettings):
    """Every limit the service enforces; each has an environment variable ``FLATCAD_<NAME>``."""

    model_config = SettingsConfigDict(env_prefix="FLATCAD_", extra="ignore")

    cache_path: Path = Field(
        Path("./flatcad-cache.sqlite3"),
        description="SQLite file holding computed closed forms and job records (FLATCAD_CACHE_PATH).",
    )
    cache_access: Access = Field(
        "read_write",
        description="How the cache file is opened: read_write (read-only when it cannot be written), read_only "
        "(serve a shared cache without changing it), immutable (read-only media: no locks, other writers' commits "
        "unseen) (FLATCAD_CACHE_ACCESS).",
    )
    time_budget: float = Field(
        300.0, gt=0, description="Default and maximum wall-clock seconds of one computation."
    )
    kill_grace: float = Field(
        2.0, ge=0,
        description="Seconds a worker may overrun its time budget (the engine stops itself first) "
        "before it is killed and replaced.",
    )
    max_request_bytes: int = Field(1_000_000, gt=0, description="Largest accepted request body.")
    max_formula_length: int = Field(20_000, gt=0, description="Longest accepted formula text.")
    max_variables: int = Field(12, gt=0, description="Most distinct variables in one problem.")
    max_degree: int = Field(40, gt=0, description="Highest total degree of a polynomial in a problem.")
    # Bounds on the exact arithmetic of reading request text, checked before doing it (the
    # parser expands numbers, products and powers exactly: `1e999999999` is 31 bytes).
    max_number_digits: int = Field(
        _PARSE.max_number_digits, gt=0, le=4300,
        description="Most digits of one number literal (Python converts at most 4300).")
    max_decimal_exponent: int = Field(
        _PARSE.max_decimal_exponent, gt=0, description="Largest |e| of a literal such as 1e-3.")
    max_number_bits: int = Field(
        _PARSE.max_number_bits, gt=0, le=14_000,
        description="Most bits of any exact number in a request: a literal, a power or product of constants, "
        "a coefficient once a relation is scaled to integers (results must print within 4300 digits).")
    max_nesting_depth: int = Field(
        _PARSE.max_nesting_depth, gt=0, le=100,
        description="Deepest nesting of parentheses, signs, not, quantifiers and powers (the parser recurses: "
        "at most 100 keeps it within Python's recursion limit).")
    max_term_products: int = Field(
        _PARSE.max_term_products, gt=0,
        description="Most term-by-term products spent expanding the products and powers of one text.")
    cell_budget: int = Field(200_000, gt=0, description="Default and maximum number of CAD cells.")
    max_points: int = Field(10_000, gt=0, description="Most points in one /contains request.")
    max_boxes: int = Field(200_000, gt=0, description="Maximum of limits.max_boxes and limits.max_output of "
                           "certified boxes; the trajectory endpoint's max_boxes when the request gives none.")
    max_depth: int = Field(40, gt=0, description="Maximum of limits.max_depth of certified boxes; the trajectory "
                           "endpoint's max_depth when the request gives none.")
    workers: int = Field(2, gt=0, le=64, description="Number of computation worker processes per server process.")
    start_method: Literal["spawn", "forkserver"] = Field(
        "spawn", description="multiprocessing start method of the workers (never 'fork': the server has threads)."
    )
    worker_start_timeout: float = Field(60.0, gt=0, description="Seconds a new worker may take to import the engine.")
    max_queue: int | None = Field(
        None, ge=0,
        description="Most computations waiting for a busy worker pool (default: 4 per worker); beyond it a request "
        "gets 503 overloaded with Retry-After. Time in the queue counts against the time budget.")
    worker_check_interval: float = Field(
        0.5, gt=0, description="Seconds between the supervisor's checks for dead idle workers (replaced at once).")
    result_memory_items: int = Field(
        64, ge=0, description="Decoded results kept in memory per worker process for /contains and /instantiate."
    )

    response_memory_bytes: int = Field(
        32 * 1024 * 1024, ge=0,
        description="Bytes of cached qe answers kept in memory per server process for GET /v1/qe/{id} and repeated "
        "POST /v1/qe (checked against their stored checksum when read, dropped whenever a connection commits to "
        "the cache file); 0: none.")

    def parse_limits(self) -> ParseLimits:
        """The parser's limits for request text, from these settings."""
        return ParseLimits(max_number_digits=self.max_number_digits, max_decimal_exponent=self.max_decimal_exponent,
                           max_number_bits=self.max_number_bits, max_nesting_depth=self.max_nesting_depth,
                           max_term_products=self.max_term_products)


@lru_cache(maxsize=1)
def get_settings() -> Settings:
    """Settings of the process-wide application (tests build their own and pass them to create_app)."""
    return Settings()

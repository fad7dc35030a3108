# Types of the Rust extension module (crates/lensdist-py).
import numpy as np
from numpy.typing import NDArray

_Affine = tuple[float, float, float, float, float, float]

def models() -> list[tuple[str, str, list[str], str]]: ...
def layout_for(name: str, n: int) -> dict[str, int]: ...
def examples(name: str) -> list[tuple[str, str, dict[str, int], list[float], float]]: ...
def describe(
    name: str, direction: str, layout: dict[str, int], params: list[float]
) -> list[tuple[str, str]]: ...
def invertible_radius(
    name: str, direction: str, layout: dict[str, int], params: list[float]
) -> float: ...
def direct(
    name: str,
    direction: str,
    layout: dict[str, int],
    params: list[float],
    pts: NDArray[np.float64],
    threads: int,
    pre: _Affine | None = None,
    post: _Affine | None = None,
) -> NDArray[np.float64]: ...
def inverse(
    name: str,
    direction: str,
    layout: dict[str, int],
    params: list[float],
    pts: NDArray[np.float64],
    threads: int,
    domain_radius: float,
    max_iterations: int,
    pre: _Affine | None = None,
    post: _Affine | None = None,
    with_info: bool = True,
) -> tuple[NDArray[np.float64], NDArray[np.uint8], NDArray[np.uint32], NDArray[np.float64]]: ...
def jacobian(
    name: str,
    direction: str,
    layout: dict[str, int],
    params: list[float],
    pts: NDArray[np.float64],
    wrt: str,
    threads: int,
) -> NDArray[np.float64]: ...
def inverse_series(k: list[float], order: int) -> list[float]: ...
def simd() -> str: ...

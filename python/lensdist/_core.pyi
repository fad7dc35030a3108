# Types of the Rust extension module (crates/lensdist-py).
from typing import Any

import numpy as np
from numpy.typing import NDArray

_Affine = tuple[float, float, float, float, float, float]

def models() -> list[tuple[str, str, list[str], str]]: ...
def layout_for(name: str, n: int) -> dict[str, int]: ...
def model_table() -> list[
    tuple[str, int | None, int | None, int, list[tuple[int, dict[str, int]]]]
]: ...
def examples(name: str) -> list[tuple[str, str, dict[str, int], list[float], float]]: ...

_Flags = tuple[NDArray[np.uint8], NDArray[np.uint32], NDArray[np.float64]]

class CoreModel:
    def __init__(
        self, name: str, direction: str, layout: dict[str, int], params: list[float]
    ) -> None: ...
    def param_specs(self) -> list[tuple[str, str]]: ...
    def invertible_radius(self) -> float: ...
    def domain_end(self) -> float: ...
    def direct(
        self,
        pts: NDArray[np.float64],
        threads: int,
        pre: _Affine | None = None,
        post: _Affine | None = None,
        with_info: bool = False,
    ) -> tuple[NDArray[np.float64], _Flags | None]: ...
    def inverse(
        self,
        pts: NDArray[np.float64],
        threads: int,
        max_iterations: int,
        domain_radius: float = ...,
        pre: _Affine | None = None,
        post: _Affine | None = None,
        with_info: bool = True,
    ) -> tuple[NDArray[np.float64], _Flags | None]: ...
    def jacobian(self, pts: NDArray[np.float64], wrt: str, threads: int) -> NDArray[np.float64]: ...
    def map_image(
        self,
        width: int,
        height: int,
        inverse: bool,
        threads: int,
        pre: _Affine | None = None,
        post: _Affine | None = None,
        max_iterations: int = 100,
    ) -> tuple[NDArray[np.float32], int]: ...
    def remap_image(
        self,
        src: NDArray[Any],
        width: int,
        height: int,
        inverse: bool,
        threads: int,
        pre: _Affine | None,
        post: _Affine | None,
        max_iterations: int,
        interpolation: str,
        cubic_a: float,
        border: str,
        fill: float,
    ) -> tuple[NDArray[Any], int]: ...

def inverse_series(k: list[float], order: int) -> list[float]: ...
def simd() -> str: ...
def _test_panic(message: str) -> None: ...
def remap_image(
    src: NDArray[Any],
    map: NDArray[np.float32],
    interpolation: str,
    cubic_a: float,
    border: str,
    fill: float,
    threads: int,
) -> tuple[NDArray[Any], int]: ...

"""Plant models as FMUs: C sources, the shared FMI 2.0/3.0 glue, and their build."""

from models.build import PLANTS, build_all, build_fmu, default_fmu_dir, ensure_fmu, fmu_path
from models.errors import BuildError

__all__ = ["PLANTS", "BuildError", "build_all", "build_fmu", "default_fmu_dir", "ensure_fmu", "fmu_path"]

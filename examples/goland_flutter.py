"""Flutter and divergence speed of the Goland wing at sea level (Goland & Luke 1948: 137.2 m/s).

Run:  python examples/goland_flutter.py [OUT_DIR]        (writes goland_flutter.png/.h5)
"""

import sys
from pathlib import Path

import numpy as np

import ocmsweep as ocm


def main(out_dir: Path) -> dict:
    wing = ocm.models.wing(preset="goland", n_modes=6)
    f = ocm.flutter(wing, density=1.225, speed=np.linspace(50, 300, 60), name="goland")
    print(f"flutter speed {f.flutter_speed:.2f} m/s at {f.flutter_omega:.2f} rad/s; "
          f"divergence {f.divergence_speed:.1f} m/s")

    # a stiffer wing in torsion flutters later
    stiff = ocm.flutter(ocm.models.wing(preset="goland", GJ=1.5 * 0.99e6, n_modes=6),
                        density=1.225, speed=np.linspace(50, 300, 60), name="goland_stiff")
    print(f"GJ x 1.5: flutter speed {stiff.flutter_speed:.2f} m/s")

    out_dir.mkdir(parents=True, exist_ok=True)
    f.save(out_dir / "goland_flutter.h5")
    f.plot().savefig(out_dir / "goland_flutter.png", dpi=110)
    return {"flutter_speed": f.flutter_speed, "flutter_omega": f.flutter_omega,
            "stiff_flutter_speed": stiff.flutter_speed}


if __name__ == "__main__":
    import matplotlib
    matplotlib.use("Agg")
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "results/examples"))

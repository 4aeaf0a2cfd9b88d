"""Compile the numba kernels once and cache them (``python -m digtwin._warm``, run by the
Makefile's install step): the first run of each kernel compiles it (about a minute and a
half on two cores), and a test session's workers would otherwise each compile the same
kernels at once. Small runs of each path: the two formulations, LuGre friction, the
batch kernel, the stepper, the planner. Nothing is written but numba's cache."""

from __future__ import annotations


def main() -> None:
    import warnings

    import digtwin
    from .reference import Reference
    from .simulate import PlantStepper, simulate, simulate_batch
    from .tasks.dig import run_dig
    warnings.simplefilter("ignore")
    rig = digtwin.load_rig()
    run_dig(rig)
    ref = Reference.step(rig, xp0=0.2, xm0=0.142, xp1=0.21, xm1=0.15, t_step=0.02, duration=0.05)
    simulate(rig, ref, formulation="thesis")
    lugre = rig.with_overrides({"horizontal.friction.law": "lugre", "tilt.friction.law": "lugre"}, source="warm")
    simulate(lugre, ref)
    simulate_batch([rig], ref)
    simulate_batch([lugre], ref)
    st = PlantStepper(rig)
    st.step(1e-3, 0.0, 0.0)
    st.outputs()


if __name__ == "__main__":
    main()

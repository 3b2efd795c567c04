"""Write the bipedknee notebooks (without outputs) with nbformat: python notebooks/make_notebooks.py"""

import shutil
import subprocess
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

OUT = Path(__file__).resolve().parent


def notebook(cells, prefix):
    """A notebook of ``(kind, text)`` cells with ids ``<prefix>-<index>`` (stable across runs)."""
    nb = new_notebook()
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    nb.metadata["language_info"] = {"name": "python"}
    for kind, text in cells:
        text = text.strip("\n")
        nb.cells.append(new_markdown_cell(text) if kind == "md" else new_code_cell(text))
    for index, cell in enumerate(nb.cells):  # stored without outputs
        cell.id = f"{prefix}-{index:02d}"
        if cell.cell_type == "code":
            cell.outputs = []
            cell.execution_count = None
    return nb


INSPECT = [
    (
        "md",
        """
# 1. The two bipeds and their dynamics

This notebook loads the two planar bipeds of the study, one with single-axis (revolute) knees and
one with four-bar knees, and looks at what the dynamic model gives: the kinematic tree that
Pinocchio builds from the URDF, the loop closures of the four-bar knees, the matrices of the
single-support equation of motion

$$A(\\Theta)\\,\\ddot\\Theta + C(\\Theta, \\dot\\Theta)\\,\\dot\\Theta + G(\\Theta) = D_\\Gamma\\,\\Gamma$$

in the seed's coordinates $\\Theta = (\\theta_1, \\theta_2, \\theta_3, \\theta_4, q_1)$ [rad], the
polycentric knee's instantaneous centre of rotation, and an energy check of the passive motion.
Everything is computed by the library; the notebook only prints and plots.
""",
    ),
    (
        "code",
        """
%matplotlib inline
import matplotlib.pyplot as plt
import numpy as np
from scipy.integrate import solve_ivp

import bipedknee as bk
from bipedknee.model.fourbar import center_over_flexion

np.set_printoptions(precision=4, suppress=True, linewidth=110)
robots = {name: bk.load_biped(name) for name in ("revolute", "fourbar")}
for biped in robots.values():
    print(biped)
""",
    ),
    (
        "md",
        """
## The URDF tree

`biped.model` is the URDF tree (rooted at the trunk) mounted on a free planar base of three
joints `base_x`, `base_z`, `base_pitch` placed at the hip. Each line is a joint, from its parent
joint to itself, with the links it carries. The four-bar knee adds the bars `b` and `d`: the tree
runs thigh -> bar d -> shin -> bar b, and bar b's tip is cut from the thigh (the loop closure
below).
""",
    ),
    (
        "code",
        """
import pinocchio as pin

for name, biped in robots.items():
    model = biped.model
    print(f"{name}: {model.njoints - 1} joints, {model.nq} tree coordinates X")
    for joint in range(1, model.njoints):
        links = [
            f.name
            for f in model.frames
            if f.parentJoint == joint and f.type == pin.FrameType.BODY
        ]
        parent = model.names[model.parents[joint]]
        print(f"  {parent:>18} -> {model.names[joint]:<18} links: {', '.join(links)}")
    print()
""",
    ),
    (
        "md",
        """
## Loop closures of the four-bar knees

URDF cannot describe a closed chain, so each knee loop is cut and declared in the description's
`<bipedknee>` element: the two frames must coincide in the sagittal plane (x and z). The reference
joint positions are an assembled configuration that starts the solver; `four_bar` holds the
geometry (lengths in m, offset angles in rad) of the seed's closure equations.
""",
    ),
    (
        "code",
        """
for name, biped in robots.items():
    closures = biped.description.closures
    print(f"{name}: {len(closures)} loop closure(s)")
    for closure in closures:
        print(f"  {closure.name}: {closure.frame1} == {closure.frame2}")
        print(f"    reference {dict(closure.reference)}")
        lengths = {k: v for k, v in closure.four_bar.items() if k.startswith(("l_", "beta"))}
        print(f"    geometry  {lengths}")
""",
    ),
    (
        "md",
        """
## A, C and G at a posture

A walking posture (stance knee flexed by 0.3 rad, swing knee by 0.6 rad) with joint rates
$\\dot\\Theta$ [rad/s]. $A$ is the 5 x 5 inertia matrix [kg m^2], $C$ the Coriolis matrix (with
$\\dot A - 2C$ skew-symmetric), $G$ the gravity forces [N m]. The four-bar robot's loops are solved
inside these calls.
""",
    ),
    (
        "code",
        """
theta = np.array([-0.3, 0.1, -0.2, -0.6, 0.1])
dtheta = np.array([0.5, -0.3, 0.2, 1.0, -1.2])
for name, biped in robots.items():
    A = biped.mass_matrix(theta)
    C = biped.coriolis_matrix(theta, dtheta)
    G = biped.gravity_vector(theta)
    print(f"--- {name}\\nA =\\n{A}\\nC =\\n{C}\\nG = {G}")
    h = 1e-6  # dA/dt by a central difference along dtheta
    dA = (biped.mass_matrix(theta + h * dtheta) - biped.mass_matrix(theta - h * dtheta)) / (2 * h)
    N = dA - 2 * C
    print(f"largest entry of (dA/dt - 2C) + its transpose: {np.abs(N + N.T).max():.2e}")
""",
    ),
    (
        "md",
        """
## The knee's instantaneous centre of rotation

A revolute knee turns about a fixed axis. The four-bar knee's thigh rolls and slides on the shin:
its instantaneous centre of rotation (the intersection of the bar lines) moves with flexion. The
plot shows it in the shin frame, relative to the knee point $K_s$ (x forward, z along the shin), from
full extension to 86 degrees of flexion.
""",
    ),
    (
        "code",
        """
flexion = np.linspace(0.0, 1.5, 61)  # -theta1 [rad]
center = 1000 * center_over_flexion(robots["fourbar"], flexion)  # [mm]

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
ax1.plot(np.degrees(flexion), center[:, 0], label="x (forward)")
ax1.plot(np.degrees(flexion), center[:, 1], label="z (along the shin)")
ax1.set(xlabel="knee flexion [deg]", ylabel="centre relative to K_s [mm]")
ax1.legend()
points = ax2.scatter(center[:, 0], center[:, 1], c=np.degrees(flexion), s=12)
ax2.set(xlabel="x [mm]", ylabel="z [mm]", title="path of the centre in the shin frame")
ax2.set_aspect("equal", adjustable="datalim")
fig.colorbar(points, ax=ax2, label="flexion [deg]")
fig.tight_layout()
print(f"the centre moves by {np.ptp(center[:, 0]):.1f} mm in x and {np.ptp(center[:, 1]):.1f} mm in z")
""",
    ),
    (
        "md",
        """
## Energy check of the passive dynamics

With zero motor torques and the stance foot pinned, single support is a conservative system: the
total energy $T + V$ must stay constant. The forward dynamics of the library are integrated for
0.5 s with SciPy (DOP853, tight tolerances) from the walking posture and rates above. Without
motors the robot collapses (joint stops and the ground are not part of this check); the energy
drift stays at the level of the integration error. (Far beyond the knee stops, where the four-bar
approaches a toggle position, the loop solver can jump to the other assembly branch and the check
fails: keep such experiments inside the knee range.)
""",
    ),
    (
        "code",
        """
theta0, dtheta0 = theta, dtheta  # the walking posture and rates above
zero = np.zeros(4)

fig, ax = plt.subplots(figsize=(6, 3.5))
for name, biped in robots.items():

    def rhs(t, y, biped=biped):
        return np.concatenate([y[5:], biped.forward_dynamics(y[:5], y[5:], zero)])

    solution = solve_ivp(
        rhs, (0.0, 0.5), np.concatenate([theta0, dtheta0]), method="DOP853", rtol=1e-10, atol=1e-10,
        t_eval=np.linspace(0.0, 0.5, 101),
    )
    energy = np.array(
        [biped.kinetic_energy(y[:5], y[5:]) + biped.potential_energy(y[:5]) for y in solution.y.T]
    )
    drift = energy - energy[0]
    ax.plot(solution.t, drift, label=name)
    print(f"{name}: E(0) = {energy[0]:.3f} J, max |E - E(0)| = {np.abs(drift).max():.2e} J, "
          f"q1 at 0.5 s = {solution.y[4, -1]:.2f} rad")
ax.set(xlabel="time [s]", ylabel="E - E(0) [J]", title="total energy, passive motion")
ax.legend()
fig.tight_layout()
""",
    ),
]

OPTIMIZE = [
    (
        "md",
        """
# 2. Energy-optimal gaits at 1 m/s

For each robot the library finds the energy-optimal cyclic gait at 1 m/s (seed section IV): cubic
virtual constraints $\\theta_i = f_i(q_1)$, the zero dynamics in closed form, an impulsive impact
with leg exchange, and the constraints of the seed's eqs. (31)-(35) (friction, clearance,
motor limits, joint stops). `optimize_gait` takes a few seconds per robot.
""",
    ),
    (
        "code",
        """
%matplotlib inline
import matplotlib.pyplot as plt

import bipedknee as bk

gaits = {name: bk.optimize_gait(name, 1.0) for name in ("revolute", "fourbar")}
for gait in gaits.values():
    print(gait.summary(), end="\\n\\n")
""",
    ),
    (
        "md",
        """
## Joint angles against $q_1$

$q_1$, the absolute angle of the stance shin, decreases during a step and plays the role of time in
the virtual constraints; the joint angles $\\theta_1 .. \\theta_4$ are cubic polynomials of it.
""",
    ),
    (
        "code",
        """
fig, axes = plt.subplots(1, 4, figsize=(14, 3.2), sharex=True)
for name, gait in gaits.items():
    q = gait.samples.q
    for i, ax in enumerate(axes):
        ax.plot(q[:, 4], q[:, i], label=name)
        ax.set(xlabel="q1 [rad]", ylabel=f"{bk.THETA_NAMES[i]} [rad]")
axes[0].legend()
axes[0].invert_xaxis()  # q1 decreases during the step
fig.tight_layout()
""",
    ),
    (
        "md",
        """
## Motor torques and the ground reaction

The torques $\\Gamma$ of the four motors (stance knee, stance hip, swing hip, swing knee) over a
step, and the reaction $(R_x, R_z)$ on the stance foot of the seed's eq. (2). The friction cone
requires $|R_x| \\le \\mu R_z$ and $R_z > 0$ (no take-off).
""",
    ),
    (
        "code",
        """
fig, axes = plt.subplots(2, 4, figsize=(14, 5.5), sharex="col")
for row, (name, gait) in enumerate(gaits.items()):
    s = gait.samples
    for i, ax in enumerate(axes[row]):
        ax.plot(s.t, s.torque[:, i])
        ax.set(title=f"{name}: {bk.ACTUATORS[i]}", ylabel="torque [N m]")
for ax in axes[-1]:
    ax.set_xlabel("time [s]")
fig.tight_layout()

fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 3.5))
for name, gait in gaits.items():
    s = gait.samples
    ax1.plot(s.t, s.ground_reaction[:, 0], label=f"{name} R_x")
    ax1.plot(s.t, s.ground_reaction[:, 1], "--", label=f"{name} R_z")
    ax2.plot(s.t, s.ground_reaction[:, 0] / s.ground_reaction[:, 1], label=name)
    ax2.axhline(gait.friction_coefficient, color="grey", lw=0.8)
    ax2.axhline(-gait.friction_coefficient, color="grey", lw=0.8)
ax1.set(xlabel="time [s]", ylabel="ground reaction [N]")
ax2.set(xlabel="time [s]", ylabel="R_x / R_z", title="friction use (grey: the cone)")
ax1.legend(fontsize=8)
ax2.legend()
fig.tight_layout()
""",
    ),
    (
        "md",
        """
## Stability: full hybrid simulation

`bipedknee.gait.simulate` integrates the full-order hybrid model (single support with an input-output
linearising controller, impacts, leg exchange) for 6 steps from a perturbed start. On the hybrid
zero dynamics the step-to-step map of $\\sigma_-^2$ (the squared angular momentum before impact)
is linear with slope $\\delta^2$, so the measured multiplier must match the gait's $\\delta^2$; the
gait is stable when $|\\delta| < 1$.
""",
    ),
    (
        "code",
        """
for name, gait in gaits.items():
    result = bk.simulate(gait, steps=6)
    print(f"{name}: multiplier {result.multiplier:.6f}, delta^2 {gait.delta ** 2:.6f}, "
          f"relative difference {abs(result.multiplier / gait.delta ** 2 - 1):.1e}")
""",
    ),
]

REPLAY = [
    (
        "md",
        """
# 3. Replaying a gait in Meshcat

`bipedknee.export_html` writes a replay of a gait as one self-contained HTML page: the robot drawn
from its URDF primitives walks step after step (the legs alternate, the robot advances), the
camera looks at the sagittal plane from the side and follows the hip, and the scene shows the
centre of mass and its path, the ground reaction on the stance foot (an arrow of 1 mm/N) and, for
four-bar knees, the knees' instantaneous centres of rotation (magenta). The page inlines three.js
and the scene and fetches nothing, so this notebook embeds it in its output: the stored notebook,
and the documentation built from it, show the replay without a kernel or a server.

`bipedknee.viz.replay` and `bipedknee.show` draw the same scene live, on a local Meshcat server.
""",
    ),
    (
        "code",
        """
from html import escape
from pathlib import Path
from tempfile import TemporaryDirectory

import numpy as np
from IPython.display import HTML

import bipedknee as bk

gait = bk.optimize_gait("fourbar", 1.0)
print(gait.summary())
""",
    ),
    (
        "md",
        """
## The offline page

The page is written into a temporary folder that is removed as soon as it is read, and embedded
with an iframe's `srcdoc` (the "Open Controls" menu has play, pause and a time slider). Saved as a
file, `replay.html#t=0.3` shows the gait paused at 0.3 s; the command line writes the same page:
`bipedknee replay gait.json --html replay.html`.
""",
    ),
    (
        "code",
        """
with TemporaryDirectory(prefix="bipedknee-replay-") as folder:
    page = bk.export_html(gait, Path(folder) / "replay.html", steps=6)
    text = page.read_text(encoding="utf-8")
print(f"{page.name}: {len(text.encode()) / 1e6:.2f} MB, self-contained")
style = "width: 100%; height: 450px; border: none"
HTML(f'<div><iframe srcdoc="{escape(text)}" style="{style}"></iframe></div>')
""",
    ),
    (
        "md",
        """
## Live scene

`replay` starts a Meshcat server bound to 127.0.0.1, prints the viewer's URL and plays the gait
(`rate=0.5`: half speed). It returns a `BipedVisualizer`, Pinocchio's `MeshcatVisualizer` of the
biped, to keep drawing on. The viewer lives as long as the server, that is until `close()` or the
end of the kernel, so it is not embedded here: open the URL in a browser on the kernel's machine
while the kernel runs.
""",
    ),
    (
        "code",
        """
vis = bk.replay(gait, steps=6, rate=0.5)
""",
    ),
    (
        "md",
        """
## A single configuration

`show` displays one configuration $\\Theta$ with the chosen stance foot at the origin, live as
well. Meshcat's `render_static` embeds a self-contained snapshot of the scene, which stays
interactive (orbit with the mouse) after the server has stopped.
""",
    ),
    (
        "code",
        """
still = bk.show("fourbar", np.array([-0.4, 0.15, -0.25, -0.8, 0.1]), stance="left")
still.render_static(height=350)
""",
    ),
    (
        "md",
        """
`close()` stops the servers now; they would stop with the kernel anyway.
""",
    ),
    (
        "code",
        """
vis.close()
still.close()
""",
    ),
]

NOTEBOOKS = {
    "01_inspect_dynamics.ipynb": INSPECT,
    "02_optimize_gait.ipynb": OPTIMIZE,
    "03_replay.ipynb": REPLAY,
}
for name, cells in NOTEBOOKS.items():
    nb = notebook(cells, Path(name).stem)
    nbformat.validate(nb)
    nbformat.write(nb, OUT / name)
    print("wrote", OUT / name)

# the stored notebooks are ruff-formatted (ruff format --check . covers them)
if shutil.which("ruff"):
    subprocess.run(
        ["ruff", "format", "--quiet", *(str(OUT / name) for name in NOTEBOOKS)], check=True
    )
else:
    print("ruff not found: run `ruff format notebooks/` before committing")

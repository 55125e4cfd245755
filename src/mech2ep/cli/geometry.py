"""``mech2ep geometry``: generate (or fill a user's surface into) a fibred particle heart."""

from __future__ import annotations

from pathlib import Path

import typer


def geometry(
    template: int = typer.Option(
        1, "--template", "-t", help="Template number (see --list-templates)."
    ),
    seed: int = typer.Option(0, "--seed", "-s", help="Seed of the deformation and fibre angles."),
    dp: float = typer.Option(2.0, "--dp", help="Particle spacing, mm (the paper's: 2)."),
    out: Path = typer.Option(
        Path("heart.vtu"), "--out", "-o", help="Output .vtu (the surface goes beside it as .vtp)."
    ),
    png: Path | None = typer.Option(
        None, "--png", help="Also render the fibres, coloured by helix angle, to this PNG."
    ),
    surface: Path | None = typer.Option(
        None,
        "--surface",
        help="Fill this closed surface (STL/OBJ/PLY/VTK/VTP) instead of a template.",
    ),
    shape: str | None = typer.Option(
        None,
        "--shape",
        help="Fill a shape that is not a heart instead: teapot, ring, bent-tube, or blob (a "
        "random shell drawn from --seed).",
    ),
    n_deform: int | None = typer.Option(
        None, "--n-deform", help="FFD control points per axis (default: drawn from 8-20)."
    ),
    sigma_deform: float | None = typer.Option(
        None,
        "--sigma-deform",
        help="FFD noise, normalised lattice units (default: drawn from 0.05-0.3).",
    ),
    theta_epi: float | None = typer.Option(
        None,
        "--theta-epi",
        help="Epicardial helix angle, degrees (default: drawn from -90 to -60).",
    ),
    theta_endo: float | None = typer.Option(
        None,
        "--theta-endo",
        help="Endocardial helix angle, degrees (default: theta-epi + 80 to 120).",
    ),
    list_templates: bool = typer.Option(
        False, "--list-templates", help="Print the templates, one per line, and exit."
    ),
) -> None:
    """Generate a unique bi-ventricular heart with rule-based fibres (or fill --surface or
    --shape)."""
    from mech2ep.geometry import list_templates as template_lines

    if list_templates:
        for line in template_lines():
            typer.echo(line)
        return

    from rich.console import Console

    from mech2ep.cli.checks import check_output
    from mech2ep.errors import Mech2epError
    from mech2ep.geometry import Heart, check_heart_path, make_heart, save_heart
    from mech2ep.geometry.io import surface_path
    from mech2ep.geometry.shapes import shape_names

    if surface is not None and shape is not None:
        raise Mech2epError("--surface and --shape: give one of them, not both")
    if shape is not None and shape not in shape_names():
        raise Mech2epError(f"--shape {shape}: use one of {', '.join(shape_names())}")
    # bad places fail before the work, not after; an existing heart or picture is replaced
    check_output(check_heart_path(out), what="--out", overwrite=None)
    check_output(surface_path(out), what="--out", overwrite=None)
    if png is not None:
        from mech2ep.analysis.scene import check_png_path

        check_output(check_png_path(png), what="--png", overwrite=None)
    source = surface or (f"shape {shape}" if shape else f"template {template}, seed {seed}")
    with Console(stderr=True).status(f"building the heart ({source}, dp {dp:g} mm)"):
        if surface is not None:
            heart = Heart.from_surface(
                surface, dp, seed, theta_epi=theta_epi, theta_endo=theta_endo
            )
        elif shape is not None:
            heart = Heart.from_shape(shape, dp, seed, theta_epi=theta_epi, theta_endo=theta_endo)
        else:
            heart = make_heart(
                template,
                seed,
                dp,
                n_deform=n_deform,
                sigma_deform=sigma_deform,
                theta_epi=theta_epi,
                theta_endo=theta_endo,
            )
    written = save_heart(heart, out)
    info = heart.info
    typer.echo(
        f"{heart.n_particles} particles, myocardial volume {heart.total_volume / 1000:.1f} mL "
        f"(surface {info['surface_volume_mm3'] / 1000:.1f} mL), dp {dp:g} mm"
    )
    if "redraws" in info:
        typer.echo(
            f"template {template}, seed {seed}: N_deform {info['n_deform']}, sigma_deform "
            f"{info['sigma_deform']:.3f}, {info['redraws']} folding deformation(s) redrawn"
        )
    typer.echo(
        f"helix angles: epicardium {info['theta_epi']:.1f}°, endocardium {info['theta_endo']:.1f}°"
    )
    typer.echo(f"wrote {written} and {written.with_suffix('.vtp')}")
    if png is not None:
        from mech2ep.analysis import render_fibres

        typer.echo(f"wrote {render_fibres(heart, png)}")

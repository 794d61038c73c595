"""Ready-to-run examples shipped inside the package: configs and the synthetic sample logs.

The files live in this package (read with :mod:`importlib.resources`), so they are there in
an installed pamid without the repository. :func:`write` copies one example into a folder
(``pamid example NAME DIR`` on the command line): its config, the logs it reads and a
README.md that says how to run it.

The configs here are the repository's ``configs/`` files of the same name with their paths
made relative to the example folder (``data/...`` for the logs, ``runs/...`` for the
results); every other key is the same, so an example gives the same numbers as the
repository's config.

>>> from pamid import examples
>>> examples.names()
['hosmc-paper', 'paper', 'quickstart', 'tune-quick']
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from pamid.errors import OutputError, PamidError, shown

__all__ = ["Example", "EXAMPLES", "names", "config_resource", "write"]


@dataclass(frozen=True)
class Example:
    """One shipped example.

    Parameters
    ----------
    name : str
        The example's name (``pamid example NAME``); its config is ``NAME.yaml``.
    command : str
        The pamid command that runs its config (``identify``, ``control``, ...).
    summary : str
        One line: what running it does.
    data : tuple of str
        The files of ``data/`` the config reads.
    """

    name: str
    command: str
    summary: str
    data: tuple[str, ...] = ()

    @property
    def config(self) -> str:
        """The config's file name."""
        return f"{self.name}.yaml"


_SAMPLE = ("sample_short.csv", "sample_long.csv", "README.md")

#: every shipped example, by name
EXAMPLES: dict[str, Example] = {
    e.name: e
    for e in (
        Example(
            "quickstart",
            "identify",
            "identifies the arm's nine parameters from two synthetic logs (population 80, 200 generations)",
            _SAMPLE,
        ),
        Example(
            "paper",
            "identify",
            "identifies the arm with the paper's GA settings (population 500, 1000 generations)",
            _SAMPLE,
        ),
        Example(
            "hosmc-paper",
            "control",
            "runs the HOSMC with the paper's Table 5 gains on the paper plant, at theta2 = 0 and 180 deg",
        ),
        Example(
            "tune-quick",
            "tune-controller",
            "tunes the HOSMC gains with a short GA (population 40, 25 generations) on the paper's two scenarios",
        ),
    )
}


def names() -> list[str]:
    """The names of the shipped examples, sorted."""
    return sorted(EXAMPLES)


def _get(name: str) -> Example:
    try:
        return EXAMPLES[name]
    except KeyError:
        raise PamidError(
            f"no example named {shown(name)}", where="pamid example", hint="the examples are " + ", ".join(names())
        ) from None


def config_resource(name: str):
    """The packaged config of example ``name`` as an :mod:`importlib.resources` traversable;
    its logs are in the ``data`` folder beside it (``config_resource(name).parent / "data"``
    in a package installed as files)."""
    return resources.files(__name__) / _get(name).config


def write(name: str, folder: str | Path) -> list[Path]:
    """Copy example ``name`` into ``folder``: its config, the logs it reads under ``data/``
    and a README.md that says how to run it.

    Parameters
    ----------
    name : str
        One of :func:`names`.
    folder : str or Path
        The folder to write; created if missing. It must not exist as a file, nor hold anything.

    Returns
    -------
    list of Path
        The files written, the config first.

    Raises
    ------
    PamidError
        For an unknown name.
    OutputError
        When ``folder`` is a file or a folder that is not empty, or cannot be written.
    """
    example = _get(name)
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError("exists and is not a folder", where=str(folder), hint="give a new folder for the example")
    if folder.is_dir() and any(folder.iterdir()):
        raise OutputError(
            "the folder is not empty", where=str(folder), hint="give a new or empty folder; nothing was written"
        )
    package = resources.files(__name__)
    config = folder / example.config
    readme = (
        f"# pamid example: {example.name}\n\n"
        f"`pamid {example.command} {example.config}` (from this folder) {example.summary}; "
        f"the results go to `{_output_dir(package / example.config)}`.\n"
    )
    try:
        folder.mkdir(parents=True, exist_ok=True)
        written = [config]
        config.write_bytes((package / example.config).read_bytes())
        if example.data:
            (folder / "data").mkdir(exist_ok=True)
        for file in example.data:
            target = folder / "data" / file
            target.write_bytes((package / "data" / file).read_bytes())
            written.append(target)
        (folder / "README.md").write_text(readme, encoding="utf-8")
        written.append(folder / "README.md")
    except OSError as exc:
        raise OutputError(f"cannot write the example: {exc.strerror or exc}", where=str(folder)) from None
    return written


def _output_dir(config) -> str:
    """The ``output_dir`` line of a packaged config (text, not parsed: it is ours)."""
    for line in config.read_text(encoding="utf-8").splitlines():
        if line.startswith("output_dir:"):
            return line.split(":", 1)[1].strip()
    return "."

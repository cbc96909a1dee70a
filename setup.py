"""Build of the optional C entry of the tension kernel (``solvers.tension.kernel._entry``).

Everything else is declared in pyproject.toml. The extension is optional: where no C compiler
is found the install goes on without it and the kernel is entered from Python
(``solvers.tension.kernel.centry``)."""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "solvers.tension.kernel._entry",
            ["solvers/tension/kernel/_entry.c"],
            extra_compile_args=["-O2"],
            optional=True,
        )
    ]
)

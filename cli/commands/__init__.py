"""The command adapters: each ``run_*`` takes checked input and a stage directory, writes the
command's files, prints its summary and returns an :class:`~cpgdesign.cli.status.ExitCode`.

The computation they call lives in :mod:`cpgdesign.design`, :mod:`cpgdesign.codegen` and
:mod:`cpgdesign.verification`, which write no files, print nothing and pick no exit status.
"""

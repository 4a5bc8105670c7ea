"""The neutral base every other part may import, and which imports none of them.

- :mod:`~ngsim_gail.base.errors`: the project's error taxonomy (bad input: exit 2; a run that
  fails: exit 1);
- :mod:`~ngsim_gail.base.outputs`: atomic, non-clobbering output writing;
- :mod:`~ngsim_gail.base.guard`: the guard every command-line entry point runs its body in;
- :mod:`~ngsim_gail.base.schema`: the NGSIM frame length and the cleaned-trajectory schema.
"""

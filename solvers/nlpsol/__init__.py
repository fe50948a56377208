"""The backends that hand the shared problem to a CasADi ``nlpsol`` plugin: IPOPT, the ``sqpmethod``
family (the active set among it), fatrop and alpaqa, on the transcription and call of ``backend``.
"""

"""Robot drawing templates (v2 ``rps.patch_creation``)."""

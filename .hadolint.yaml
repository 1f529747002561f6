# Debian package versions move with the base image; pinning them would break every rebuild.
ignored:
  - DL3008

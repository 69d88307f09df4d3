# The expert with Voxblox's fast integration (gbplanner1's method: fast); every other field at its default.
map:
  integration: fast

// The accumulators' overflow bound, one definition for every resolve pass (vbct/structures/lattice.py has the
// host's copy): a channel sums 255 * w per fragment in 32 bits, so one voxel may receive at most
// MAX_WEIGHT_PER_VOXEL = (2^32 - 1) / 255 = 16,843,009 units of weight (4,210,752 fully covered MSAA-4x
// fragments, or 16.8 M binary ones); the resolve pass flags a voxel past it and the host raises an error.
#define MAX_WEIGHT_PER_VOXEL 16843009u

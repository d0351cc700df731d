/*
 * plant_link.h - the records exchanged with `python -m virtual_rhino.plant_link`
 * (virtual_rhino/plant_link.py documents the same layout; little-endian, packed).
 *
 * Why a child process and pipes (the coupling of ArduPilot's SITL): the
 * Python Plant and the scenes stay the project's one physics, the firmware
 * stays the unmodified portable core, and in lockstep the child performs
 * exactly the Plant.step() calls the Python device performs (same volts, same
 * step lengths), so a scenario gives the same figures through either device.
 * One fixed-size record per step keeps the link trivial to parse on both
 * sides; a pipe round trip costs tens of microseconds, well inside a 1 ms tick.
 */
#ifndef RHINO_FW_PLANT_LINK_H
#define RHINO_FW_PLANT_LINK_H

#define PL_MAX_MOTORS 8
#define PL_MAX_CELLS 8
#define PL_DESC_BYTES (4 + 2 + 12 * PL_MAX_MOTORS + 12 * PL_MAX_CELLS) /* 198 */
#define PL_REQ_BYTES (8 + 2 * PL_MAX_MOTORS)                           /* 24 */
#define PL_SAMPLE_BYTES (4 * PL_MAX_MOTORS + 2 * PL_MAX_CELLS + 4 + 24)   /* 76 */
#define PL_OP_STEP 1u
#define PL_OP_SAMPLE 2u
#define PL_OP_QUIT 3u

#endif

/*
 * thmb_robot.c - the generated model of the robot the core is built for: robots/<ROBOT>/gen/thmb_robot_gen.c (found
 * through -Irobots/<ROBOT>/gen, `make ROBOT=<name>`), compiled as one of the core's sources so that every build of
 * the core (host, target, tests, analysis) picks the same robot with the same flags.
 *
 * SPDX-License-Identifier: MIT
 */
/* MISRA-DEVIATION(Rule 20.? / Dir 4.? include of a .c file): the generated model is one translation unit with this
 * file; the robot is chosen by the include path alone. */
#include "thmb_robot_gen.c"

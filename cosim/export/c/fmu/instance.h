/* The names models/src/fmi3Unsupported.c (shared with the plants, reused unchanged) takes from its
 * instance header, mapped onto the controller's instance (controller_instance.h). */
#ifndef CTRL_INSTANCE_NAMES_H
#define CTRL_INSTANCE_NAMES_H

#include "controller_instance.h"

typedef CtrlStatus Status;
#define STATUS_ERROR CTRL_ERROR
#define instance_not_supported ctrl_not_supported

#endif

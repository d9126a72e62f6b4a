/*
 * Truthful statuses.  pythonfmu maps a Python exception to fmi2Fatal and a
 * do_step() returning False to fmi2Discard, and ignores what Python-side
 * initialisation decides.  The comanip slaves report an error by logging a
 * message with status fmi2Error; a call during which such a message was logged
 * returns fmi2Error here (never a better status).  So that this works whatever
 * the host asks for, the wrapper always logs; the shim passes on warnings and
 * errors always, and OK-status messages only while the host has logging on
 * (fmi2Instantiate's loggingOn, fmi2SetDebugLogging).
 */
#include <stdarg.h>
#include <stdio.h>

#include "fmi2_shim.h"

void shim_logger(fmi2ComponentEnvironment env, fmi2String instanceName, fmi2Status status, fmi2String category,
                 fmi2String message, ...)
{
    Shim *s = (Shim *)env;
    if (status == fmi2Error || status == fmi2Fatal) {
        s->error_logged = 1;
    }
    if (s->user.logger == NULL || (status == fmi2OK && !s->logging_on)) {
        return;
    }
    char buffer[8192];
    va_list args;
    va_start(args, message);
    vsnprintf(buffer, sizeof buffer, message ? message : "", args);
    va_end(args);
    s->user.logger(s->user.componentEnvironment, instanceName, status, category, "%s", buffer);
}

fmi2Status truthful_status(Shim *s, fmi2Status status)
{
    /* an error logged during the call makes OK, Warning and Discard an Error */
    return (s->error_logged && status < fmi2Error) ? fmi2Error : status;
}

/* The shim's own refusals: "<instance>: <message>" with status fmi2Error under a comanip fault category
 * (a host decides from the category, fmu_messages.py), like the slave's (ComanipSlave.error). */
fmi2Status shim_refuse(Shim *s, const char *category, const char *format, ...)
{
    char text[4096];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    shim_logger(s, s->name, fmi2Error, category, "%s: %s", s->name, text);
    return fmi2Error;
}

void host_refuse(const fmi2CallbackFunctions *functions, fmi2String instanceName, const char *category,
                 const char *format, ...)
{
    if (functions == NULL || functions->logger == NULL) {
        return;
    }
    const char *name = instanceName ? instanceName : "";
    char message[8000], text[8192];
    va_list args;
    va_start(args, format);
    vsnprintf(message, sizeof message, format, args);
    va_end(args);
    snprintf(text, sizeof text, "%s: %s", name, message); /* one "%s" argument: the simplest for any host */
    functions->logger(functions->componentEnvironment, name, fmi2Error, category, "%s", text);
}

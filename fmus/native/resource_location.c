#ifndef _GNU_SOURCE
#define _GNU_SOURCE
#endif
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <unistd.h>

#include "fmi2_shim.h"

/*
 * The resource location.
 *
 * FMI 2.0 (section 2.1.6, fmi2Instantiate) makes fmuResourceLocation a URI (RFC 3986) of
 * the unzipped FMU's resources folder; the FMU must understand "file" with an absolute path,
 * with or without an authority: file:///tmp/x/resources, file:/tmp/x/resources.  Hosts
 * percent-encode the path (fmpy's pathlib.as_uri and FMI Library: everything but
 * A-Z a-z 0-9 - . _ ~ /, so 'é' is %C3%A9, '#' %23, '(' %28, '%' %25; libcosim leaves '+'),
 * or not at all (fmusim on Linux writes "file://" and the path as it is, plus a '/').
 *
 * pythonfmu 0.7.0 (fmi2.cpp, fmi2Instantiate) turns the location into a path by replacing
 * every "%20" with a space and deleting the first "file://"; nothing else is decoded, and
 * "file:/..." and "file://localhost/..." are left as they are.  With any other escape the
 * folder does not exist; PySlaveInstance's constructor then gets no class from findClass()
 * (it returns NULL without a Python exception when it cannot open the script), so
 * handle_py_exception() does nothing and initialize() calls PyObject_Call(NULL, ...):
 * SIGSEGV in the host.
 *
 * So the shim decodes the URI itself and gives the wrapper "file://" + the plain path,
 * which the wrapper turns back into exactly that path.  Two paths cannot go that way: one
 * with "%20" in it (the wrapper would make it a space) and one that is not UTF-8 (Python's
 * sys.path and the slave's "resources" are made with PyUnicode_FromString / "s", which
 * fail on it).  Those get /proc/self/fd/<n> of the folder (folder_alias.c, shared with the FMI 3.0
 * shim).  Before calling the wrapper the shim checks that the folder holds
 * slavemodule.txt and the script it names; if not, fmi2Instantiate logs why and returns
 * NULL instead of crashing. */

static int hex_value(int c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

/* in[0..n) with %XX decoded into out; a '%' not followed by two hex digits stays as it is.
 * 0 if the result does not fit or would hold a NUL. */
static int percent_decode(const char *in, size_t n, char *out, size_t size)
{
    size_t k = 0;
    for (size_t i = 0; i < n; ++i) {
        int c = (unsigned char)in[i];
        if (c == '%' && i + 2 < n) {
            int hi = hex_value((unsigned char)in[i + 1]), lo = hex_value((unsigned char)in[i + 2]);
            if (hi >= 0 && lo >= 0) {
                c = hi * 16 + lo;
                if (c == 0) {
                    return 0;
                }
                i += 2;
            }
        }
        if (k + 1 >= size) {
            return 0;
        }
        out[k++] = (char)c;
    }
    out[k] = '\0';
    return 1;
}

static void strip_trailing_slashes(char *path)
{
    size_t n = strlen(path);
    while (n > 1 && path[n - 1] == '/') {
        path[--n] = '\0';
    }
}

static int is_directory(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISDIR(st.st_mode);
}

/* The resources folder that fmuResourceLocation names, into dir; 0 with the reason in why. */
static int resource_folder(const char *location, char *dir, size_t size, char *why, size_t why_size)
{
    if (location == NULL || location[0] == '\0') {
        snprintf(why, why_size, "fmi2Instantiate: no fmuResourceLocation (FMI 2.0: the URI of the FMU's "
                                "resources folder, e.g. file:///tmp/MyFMU/resources)");
        return 0;
    }
    const char *path = location;
    int uri = 0;
    if (strncasecmp(location, "file:", 5) == 0) {
        path = location + 5;
        uri = 1;
        if (path[0] == '/' && path[1] == '/') { /* an authority: empty or localhost */
            const char *authority = path + 2;
            const char *end = strchr(authority, '/');
            size_t n = end != NULL ? (size_t)(end - authority) : strlen(authority);
            if (!(n == 0 || (n == 9 && strncasecmp(authority, "localhost", 9) == 0))) {
                snprintf(why, why_size, "fmi2Instantiate: fmuResourceLocation %s names host '%.*s': only a "
                                        "folder on this machine can be used", location, (int)n, authority);
                return 0;
            }
            path = end != NULL ? end : "";
        }
    } else if (location[0] != '/') { /* a plain absolute path is taken too (some hosts pass one) */
        snprintf(why, why_size, "fmi2Instantiate: fmuResourceLocation %s is not a file URI with an absolute path "
                                "(FMI 2.0: file:///<path>/resources or file:/<path>/resources)", location);
        return 0;
    }
    if (path[0] != '/') {
        snprintf(why, why_size, "fmi2Instantiate: fmuResourceLocation %s has no absolute path", location);
        return 0;
    }
    if (uri) {
        /* RFC 3986: the path ends at a query or a fragment; its %XX are octets (UTF-8 for a name) */
        if (percent_decode(path, strcspn(path, "?#"), dir, size)) {
            strip_trailing_slashes(dir);
            if (is_directory(dir)) {
                return 1;
            }
        }
        /* a host that did not encode the path ("file://" + the path as it is, like fmusim) */
    }
    if (snprintf(dir, size, "%s", path) >= (int)size) {
        snprintf(why, why_size, "fmi2Instantiate: fmuResourceLocation %s is too long", location);
        return 0;
    }
    strip_trailing_slashes(dir);
    if (!is_directory(dir)) {
        char decoded[4096] = "";
        if (uri && !percent_decode(path, strcspn(path, "?#"), decoded, sizeof decoded)) {
            snprintf(decoded, sizeof decoded, "(undecodable)");
        }
        snprintf(why, why_size, "fmi2Instantiate: the resources folder of fmuResourceLocation %s does not exist "
                                "(decoded: %s)", location, uri ? decoded : path);
        return 0;
    }
    return 1;
}

/* The folder holds the slave script pythonfmu will look for (else the wrapper crashes). */
static int slave_script_present(const char *dir, char *why, size_t why_size)
{
    char path[4200], module[256] = "";
    snprintf(path, sizeof path, "%s/slavemodule.txt", dir);
    FILE *f = fopen(path, "r");
    if (f == NULL || fgets(module, sizeof module, f) == NULL) {
        if (f != NULL) {
            fclose(f);
        }
        snprintf(why, why_size, "fmi2Instantiate: %s cannot be read: the resources folder is not this FMU's", path);
        return 0;
    }
    fclose(f);
    module[strcspn(module, "\r\n")] = '\0';
    snprintf(path, sizeof path, "%s/%s.py", dir, module);
    struct stat st;
    if (module[0] == '\0' || strchr(module, '/') != NULL || stat(path, &st) != 0 || !S_ISREG(st.st_mode)) {
        snprintf(why, why_size, "fmi2Instantiate: the slave script %s is missing", path);
        return 0;
    }
    return 1;
}

/* What the wrapper gets: "file://" + a path that it turns back into the resources folder (dir). */
int location_for_wrapper(const char *location, char *out, size_t size, char *dir, size_t dir_size, char *why,
                         size_t why_size)
{
    char alias[4096];
    if (!resource_folder(location, dir, dir_size, why, why_size) || !slave_script_present(dir, why, why_size)) {
        return 0;
    }
    if (!path_for_wrapper(dir, alias, sizeof alias, "fmi2Instantiate", why, why_size)) {
        return 0;
    }
    if (snprintf(out, size, "file://%s", alias) >= (int)size) {
        snprintf(why, why_size, "fmi2Instantiate: the resources folder's path is too long");
        return 0;
    }
    return 1;
}

# Turn a text file into a C header defining `static const char NAME[]` (used to compile the
# loopback Cyclone DDS config into every binary, so the shipped file is the one in force).
file(READ "${IN}" text)
string(REPLACE "\\" "\\\\" text "${text}")
string(REPLACE "\"" "\\\"" text "${text}")
string(REPLACE "\n" "\\n\"\n\"" text "${text}")
file(WRITE "${OUT}" "/* generated from ${IN}; do not edit */\nstatic const char ${NAME}[] =\n\"${text}\";\n")

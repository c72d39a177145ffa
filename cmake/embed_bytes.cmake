# Turn a file into a C header defining `static const unsigned char NAME[]` (NUL-terminated)
# and `NAME_len`, its length without the NUL: vsm-web's page, script and style sheet, served
# from the binary itself. Bytes rather than a string literal: no limit on the length, no
# escaping of the text (embed_text.cmake is for the short loopback config).
file(READ "${IN}" hex HEX)
string(REGEX REPLACE "([0-9a-f][0-9a-f])" "0x\\1," bytes "${hex}")
file(WRITE "${OUT}" "/* generated from ${IN}; do not edit */\nstatic const unsigned char ${NAME}[] = {${bytes}0x00};\nstatic const size_t ${NAME}_len = sizeof ${NAME} - 1;\n")

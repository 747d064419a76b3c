// Editing a scene file's own text: each change touches only the lines of the
// key it changes, so the file's comments, includes, order and every other
// value stay as the user wrote them. Used where nlcs writes a scene back
// (the calibrated scene of `nlcs calibrate`, the optimised one of `nlcs
// design --optimize`). Lines are held without their newline.
#pragma once

#include <string>
#include <vector>

namespace nlcs {

std::vector<std::string> SplitSceneLines(const std::string& text);
std::string JoinSceneLines(const std::vector<std::string>& lines);  // each line + "\n"
// `s` without leading blanks and trailing blanks or carriage return.
std::string TrimBlanks(const std::string& s);
// The table a line opens ("lens" for "[lens]  # ..."), or "" for none (an
// array-of-tables header "[[x]]" included).
std::string SceneTableOf(const std::string& line);

// Removes the [table] (its header to the next header) if present.
void RemoveSceneTable(std::vector<std::string>& lines, const std::string& table);
// Replaces the value of `table.key` where the text sets it (keeping what
// precedes and follows it on its lines, its comment included) with `value`
// (TOML text, e.g. "\"3 mm\""); false if the text does not set it. An
// empty `table` names a top-level key. Throws
// SceneError (origin:line:column) if the text does not parse.
bool ReplaceSceneValue(std::vector<std::string>& lines, const std::string& origin,
                       const std::string& table, const std::string& key, const std::string& value);
// Removes an inline `key = {...}` assignment of the dotted `path` (a table
// header form is RemoveSceneTable's job); nothing if there is none.
void RemoveSceneInlineTable(std::vector<std::string>& lines, const std::string& origin,
                            const std::string& path);
// Adds the line `assignment` under [table] (after its header), or a new
// [table] at the end.
void AddToSceneTable(std::vector<std::string>& lines, const std::string& table,
                     const std::string& assignment);

// Rewrites the relative paths of the text's top-level `include` (resolved
// from `from_dir`, the folder of the file the text came from) so that they
// name the same files from `to_dir` (where the text is written); absolute
// paths stay. False if there is nothing to change.
bool RebaseSceneIncludes(std::vector<std::string>& lines, const std::string& origin,
                         const std::string& from_dir, const std::string& to_dir);

// The TOML text of a --set value as the scene reader takes it: the value
// itself if it parses as TOML ("\"500 mm\"", "3", "[1, 2]"), else the raw
// text as a quoted TOML string (--set lens.focal_length=500mm).
std::string OverrideValueText(const std::string& value);

}  // namespace nlcs

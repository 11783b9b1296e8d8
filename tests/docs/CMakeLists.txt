# The documentation's links: every relative link and image in README.md and docs/ names a file or
# folder in the repository, every #anchor a heading of its target, and no path leaves the
# repository. Needs no build, only a configured tree.
add_test(NAME doc_links_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_doc_links.py ${PROJECT_SOURCE_DIR})
set_tests_properties(doc_links_test PROPERTIES LABELS docs TIMEOUT 60)
